"""Resuming an interrupted BenchMARL training bit for bit (docs/protocol.md 7.3).

BenchMARL's own checkpoints (``checkpoint_interval``) hold the losses, the replay buffers and the
collector's counters, but not the optimisers, the random generators, the episodes in progress
or the observation the collector carries into its next step, so a run restored from one goes
on differently from one never stopped. A :class:`ResumeFile` saves all of it, with the caller's
own state (the curves so far, the snapshots), at the one point of an iteration where no update
is half done: just before its collection. It saves there at most every ``every_s`` seconds
(``EVERY_S``), atomically; a run started on the same directory with the same fingerprint (its
config, commit and numeric mode) restores it and collects the same batches from there on, so a
long run loses at most the minutes since its last save, and its numbers do not depend on where
it was stopped.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from octobench.files import atomic_path

FILE = "resume.pt"
#: Seconds between saves: a 4-arm iteration takes about 45 s in a sweep, so a stop loses a few.
EVERY_S = 300.0


class ResumeFile:
    """``<out_dir>/resume.pt``: the state of a training in progress (module docstring).

    Args:
        path: the file.
        fingerprint: what must be equal for a saved state to be resumed (JSON-like); a file of
            another fingerprint is ignored and overwritten.
        every_s: seconds between saves.
    """

    def __init__(self, path: Path, fingerprint: Mapping[str, Any], every_s: float = EVERY_S) -> None:
        if not every_s >= 0:
            raise ValueError(f"every_s = {every_s!r} is invalid: expected seconds >= 0")
        self.path, self.fingerprint, self.every_s = Path(path), dict(fingerprint), every_s

    def load(self) -> dict | None:
        """The saved state if the file holds one of this fingerprint, else None."""
        import torch

        if not self.path.is_file():
            return None
        try:
            saved = torch.load(self.path, map_location="cpu", weights_only=False)
        except Exception as exc:  # a file cut short is a run to start over, not a crash
            print(f"{self.path}: unreadable ({type(exc).__name__}: {exc}); training from the start")
            return None
        if saved.get("fingerprint") != self.fingerprint:
            print(f"{self.path}: saved by another config, commit or numeric mode; training from "
                  f"the start")
            return None
        return saved

    def attach(self, experiment: Any, own_state: Callable[[], dict], saved: dict | None) -> None:
        """Make ``experiment`` save here before its iterations' collections (``own_state()``:
        the caller's part), and, with ``saved`` (:meth:`load`), continue from it: the
        experiment's state now, its random generators once ``run()`` has seeded them."""
        if saved is not None:
            _restore(experiment, saved)
        experiment.collector = _SavingCollector(experiment.collector, self, experiment, own_state,
                                                None if saved is None else saved["generators"])

    def save(self, experiment: Any, own_state: dict) -> None:
        import torch

        state = {"fingerprint": self.fingerprint, "own": own_state, **_capture(experiment)}
        with atomic_path(self.path) as tmp:
            torch.save(state, tmp)

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


class _SavingCollector:
    """The experiment's collector, whose iterator first saves (when due) or restores the
    generators, then collects; everything else is the collector's."""

    def __init__(self, collector: Any, file: ResumeFile, experiment: Any,
                 own_state: Callable[[], dict], generators: dict | None) -> None:
        self._collector, self._file, self._experiment = collector, file, experiment
        self._own_state, self._generators = own_state, generators

    def __getattr__(self, name: str) -> Any:
        return getattr(self._collector, name)

    def __iter__(self) -> Iterator[Any]:
        batches = iter(self._collector)
        last = time.perf_counter()
        first = True
        while True:
            if first and self._generators is not None:
                _set_generators(self._generators)
            elif not first and time.perf_counter() - last >= self._file.every_s:
                self._file.save(self._experiment, self._own_state())
                last = time.perf_counter()
            first = False
            try:
                batch = next(batches)
            except StopIteration:
                return
            yield batch


def _generators() -> dict:
    import torch

    # BenchMARL's seed_everything seeds numpy's legacy global generator, so that is the one to keep
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),  # noqa: NPY002
            "python": random.getstate()}


def _set_generators(state: dict) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    random.setstate(state["python"])


def _capture(experiment: Any) -> dict:
    """What BenchMARL's ``state_dict`` holds and what it leaves out (module docstring)."""
    collector = experiment.collector
    return {
        "experiment": experiment.state_dict(),
        "optimizers": {group: {name: opt.state_dict() for name, opt in by_loss.items()}
                       for group, by_loss in experiment.optimizers.items()},
        "target_updaters": {group: _plain_attributes(updater)
                            for group, updater in experiment.target_updaters.items()},
        "carrier": collector._carrier.clone(),
        "trajectory_id": collector._traj_pool._traj_id.clone(),
        "episodes": collector.env.base_env.save_episodes(),
        "generators": _generators(),
    }


def _restore(experiment: Any, saved: dict) -> None:
    experiment.load_state_dict(saved["experiment"])
    for group, by_loss in saved["optimizers"].items():
        for name, state in by_loss.items():
            experiment.optimizers[group][name].load_state_dict(state)
    for group, attributes in saved["target_updaters"].items():
        for name, value in attributes.items():
            setattr(experiment.target_updaters[group], name, value)
    collector = experiment.collector
    collector.env.base_env.load_episodes(saved["episodes"])
    collector._carrier = saved["carrier"]
    collector._traj_pool._traj_id.copy_(saved["trajectory_id"])


def _plain_attributes(obj: Any) -> dict:
    """A target updater's counters (``HardUpdate`` counts its steps; the networks are the
    losses')."""
    if obj is None:
        return {}
    return {k: v for k, v in vars(obj).items() if isinstance(v, (bool, int, float))}
