"""Same records under forced CPU code paths (docs/protocol.md, "Same numbers everywhere"): the
units of :mod:`tests.portability.units` re-evaluated in a subprocess per variation must equal
the committed records bit for bit, wall time aside. About 40 s a variation (numba's generic
target compiles the project first): marked ``portability``, run by ``make check``."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.portability.units import UNITS

ROOT = Path(__file__).resolve().parents[1]
#: Environment of each variation, beside the host's own code paths ("host").
VARIATIONS: dict[str, dict[str, str]] = {
    "host": {},
    "numba-generic": {"NUMBA_CPU_NAME": "generic"},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    "aten-avx2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "mkl-sse4_2": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "threads-1": {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"},
    "threads-2": {"NUMBA_NUM_THREADS": "2", "OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"},
    # NumPy's loops as on a CPU without AVX-512 (an AVX2 one), and without AVX at all
    "numpy-avx2": {"NPY_DISABLE_CPU_FEATURES": "AVX512_ICL X86_V4"},
    "numpy-baseline": {"NPY_DISABLE_CPU_FEATURES": "AVX512_ICL X86_V4 X86_V3"},
    # glibc's math functions (numba's sin, cos, exp) without their FMA variants
    "libm-no-fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F"},
}


@pytest.mark.portability
@pytest.mark.parametrize("variation", list(VARIATIONS))
def test_every_record_is_the_committed_one_under_a_forced_code_path(variation, tmp_path_factory):
    env = {**os.environ, **VARIATIONS[variation]}
    if "NUMBA_CPU_NAME" in VARIATIONS[variation]:  # its own cache: never mix targets
        env["NUMBA_CACHE_DIR"] = str(tmp_path_factory.getbasetemp() / "numba-generic")
    done = subprocess.run([sys.executable, "-m", "tests.portability.units"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-3000:]
    differing = json.loads(done.stdout.splitlines()[-1])
    assert len(differing) == len(UNITS)
    assert not {unit: n for unit, n in differing.items() if n}, "records differ (unit: count)"
