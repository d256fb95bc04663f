"""Same records under forced CPU code paths (docs/protocol.md, "Same numbers everywhere"): the
units of :mod:`tests.portability.units` re-evaluated in a subprocess per variation must equal
the committed records bit for bit, wall time aside. About 40 s a variation (numba's generic
target compiles the project first): marked ``portability``, run by ``make check``."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.portability import VARIATIONS, variation_env
from tests.portability.units import UNITS

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.portability
@pytest.mark.parametrize("variation", list(VARIATIONS))
def test_every_record_is_the_committed_one_under_a_forced_code_path(variation, tmp_path_factory):
    env = variation_env(variation, tmp_path_factory.getbasetemp())
    done = subprocess.run([sys.executable, "-m", "tests.portability.units"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    differing = json.loads(done.stdout.splitlines()[-1])
    assert len(differing) == len(UNITS)
    assert not {unit: n for unit, n in differing.items() if n}, "records differ (unit: count)"
