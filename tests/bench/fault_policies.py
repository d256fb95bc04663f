"""Outside policies (``module:factory``) for the executor fault tests: one that raises, one whose
first call blocks until its process is killed."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np


class Reach:
    """Always *reach all*: deterministic, so a retried unit must give the same records."""

    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros(observations.shape[:2], dtype=np.int64)


class Exploding:
    def act(self, observations: np.ndarray) -> np.ndarray:
        raise RuntimeError("this policy explodes on purpose")


class BlocksOnce(Reach):
    """On its first ``act`` in a run, writes its pid to ``marker`` and blocks (the test kills the
    process); once the marker exists it acts like :class:`Reach`."""

    def __init__(self, marker: Path) -> None:
        self.marker = Path(marker)

    def act(self, observations: np.ndarray) -> np.ndarray:
        if not self.marker.exists():
            self.marker.write_text(str(os.getpid()))
            time.sleep(600)
        return super().act(observations)


def exploding() -> Exploding:
    return Exploding()


def blocks_once(marker: str | None = None) -> Reach:
    """:class:`BlocksOnce` on the marker given as the checkpoint, else the one named by
    ``OCTOBENCH_TEST_MARKER`` (for the CLI, which has no checkpoint flag for ``bench``), else
    :class:`Reach`."""
    marker = marker or os.environ.get("OCTOBENCH_TEST_MARKER")
    return BlocksOnce(Path(marker)) if marker else Reach()
