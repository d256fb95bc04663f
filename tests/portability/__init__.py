"""The CPU code paths another machine may take, forced on this one (docs/protocol.md 8.3), and
the units the portability test re-evaluates under each (:mod:`tests.portability.units`)."""

from __future__ import annotations

import os
from pathlib import Path

_THREADS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: Environment of each variation, beside the host's own code paths ("host").
VARIATIONS: dict[str, dict[str, str]] = {
    "host": {},
    "numba-generic": {"NUMBA_CPU_NAME": "generic"},
    "aten-default": {"ATEN_CPU_CAPABILITY": "default"},
    "aten-avx2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "mkl-sse4_2": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    "mkl-avx2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "threads-1": dict.fromkeys(_THREADS, "1"),
    "threads-2": dict.fromkeys(_THREADS, "2"),
    # NumPy's loops as on a CPU without AVX-512 (an AVX2 one), and without AVX at all
    "numpy-avx2": {"NPY_DISABLE_CPU_FEATURES": "AVX512_ICL X86_V4"},
    "numpy-baseline": {"NPY_DISABLE_CPU_FEATURES": "AVX512_ICL X86_V4 X86_V3"},
    # glibc's math functions (numba's sin, cos, exp) without their FMA variants
    "libm-no-fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F"},
}


def variation_env(name: str, scratch: Path) -> dict[str, str]:
    """This process's environment with variation ``name`` forced. numba's generic target
    compiles into its own cache under ``scratch``: the two targets' caches never mix."""
    env = {**os.environ, **VARIATIONS[name]}
    if "NUMBA_CPU_NAME" in VARIATIONS[name]:
        env["NUMBA_CACHE_DIR"] = str(scratch / "numba-generic")
    return env
