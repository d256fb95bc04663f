"""The pinned numeric mode training runs in (docs/protocol.md, "What rebuilds bit for bit").

torch's CPU math depends on the machine in two places: its own kernels pick the widest vector
code the CPU has (``ATEN_CPU_CAPABILITY``), and MKL's sgemm picks a code branch per CPU
(``MKL_CBWR``); both change the bits of a training. The pinned mode fixes both to the branch
every x86-64 CPU runs, keeps glibc's math functions off their FMA variants, and holds every
library to one thread. Each must be set before the process starts (glibc reads its tunables at
exec, torch and MKL theirs when they load), so :func:`ensure` re-executes the command under it.

``OCTOBENCH_NUMERIC_MODE=native`` runs a command as the machine would (faster, not portable).
What a run records of its mode and machine: :func:`describe`.
"""

from __future__ import annotations

import os
import platform
import re
import sys
from pathlib import Path

#: The mode's name, recorded in each ``train.json``; bump it when :data:`PINNED_ENV` changes.
MODE = "pinned-1"
#: Environment of the pinned mode.
PINNED_ENV: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "default",      # torch's kernels: the baseline x86-64 build, no AVX
    "MKL_CBWR": "COMPATIBLE",              # MKL: its one branch for Intel and other CPUs alike
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F",  # libm without FMA
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
#: torch threads of a training (intra-op sums split by thread count change the bits).
TORCH_THREADS = 1
#: ``native`` turns the mode off for a command.
SWITCH = "OCTOBENCH_NUMERIC_MODE"
#: Set by :func:`ensure` on the process it starts, so that it re-executes at most once.
_REEXEC = "OCTOBENCH_NUMERIC_MODE_REEXEC"


def start_environment() -> dict[str, str]:
    """The environment the process started with (``/proc/self/environ``; what glibc, torch
    and MKL read), or ``os.environ`` where the system has no such file."""
    try:
        raw = Path("/proc/self/environ").read_bytes()
    except OSError:
        return dict(os.environ)
    pairs = (item.partition(b"=") for item in raw.split(b"\0") if item)
    return {k.decode(errors="replace"): v.decode(errors="replace") for k, _, v in pairs}


def mismatched(env: dict[str, str] | None = None) -> dict[str, str | None]:
    """{variable: its value} for each pinned variable ``env`` (default: the start
    environment) does not hold at the pinned value."""
    env = start_environment() if env is None else env
    return {k: env.get(k) for k, v in PINNED_ENV.items() if env.get(k) != v}


def is_pinned() -> bool:
    """Whether this process started in the pinned mode (and torch, if loaded, took it)."""
    if mismatched():
        return False
    torch = sys.modules.get("torch")
    return torch is None or torch.backends.cpu.get_cpu_capability() == "DEFAULT"


def ensure(argv: list[str] | None = None) -> None:
    """Re-execute this Python process in the pinned mode unless it runs in it already or
    :data:`SWITCH` says ``native``. ``argv`` (default ``sys.orig_argv``) is the command line
    to run again, interpreter first. RuntimeError if the re-executed process is still not
    pinned (a wrapper that strips its environment)."""
    if os.environ.get(SWITCH) == "native" or not mismatched():
        return
    if os.environ.get(_REEXEC):
        raise RuntimeError(f"the pinned numeric mode did not take: {mismatched()} after "
                           f"re-executing with {PINNED_ENV}; set {SWITCH}=native to run without it")
    argv = list(sys.orig_argv if argv is None else argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *argv[1:]],
              {**os.environ, **PINNED_ENV, _REEXEC: "1"})


def worker_env() -> dict[str, str]:
    """The environment variables a worker process (a Ray worker) is started with: the pinned
    mode's, or none where this process runs native."""
    return {} if os.environ.get(SWITCH) == "native" else dict(PINNED_ENV)


#: The vector extensions :func:`cpu_flags` reports.
VECTOR_FLAGS = ("sse4_2", "avx", "fma", "avx2", "avx512f")


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; else ``platform.processor()``)."""
    match = re.search(r"^model name\s*:\s*(.+)$", _cpuinfo(), re.MULTILINE)
    return match[1].strip() if match else (platform.processor() or platform.machine())


def cpu_flags() -> list[str]:
    """Which of :data:`VECTOR_FLAGS` the CPU has (``/proc/cpuinfo``; empty where unknown)."""
    match = re.search(r"^flags\s*:\s*(.+)$", _cpuinfo(), re.MULTILINE)
    flags = set(match[1].split()) if match else set()
    return [f for f in VECTOR_FLAGS if f in flags]


def blas() -> str | None:
    """The BLAS torch was built with, as torch names it (e.g. ``Intel(R) oneAPI Math Kernel
    Library Version 2024.2-Product Build 20240605 ...``), or None if torch has no MKL."""
    import torch

    match = re.search(r"Intel\(R\)[^\n]*Math Kernel Library[^\n]*", torch.__config__.show())
    return match[0].strip() if match else None


def describe() -> dict:
    """What a training records of its numeric mode: the mode (:data:`MODE` or ``native``), the
    pinned variables as the process started with them, torch's thread count and kernel level,
    torch's version and BLAS, the machine architecture, the CPU model and its vector extensions."""
    import torch

    env = start_environment()
    return {"mode": MODE if is_pinned() else "native",
            "env": {k: env.get(k) for k in PINNED_ENV},
            "torch_threads": torch.get_num_threads(),
            "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "torch": str(torch.__version__), "blas": blas(), "machine": platform.machine(),
            "cpu": cpu_model(), "cpu_flags": cpu_flags()}


def why_not_reproducible(recorded: dict | None, here: dict) -> str | None:
    """Why a training recorded as ``recorded`` (:func:`describe` of the run that made it; None
    if it recorded none) cannot be rebuilt bit for bit by one recorded as ``here``, or None
    where the pinned mode promises it can: both pinned, on x86-64, with the same torch and BLAS.
    The CPU models may differ."""
    if recorded is None:
        return "the checkpoint records no numeric mode: it was trained before the pinned mode"
    for key, what in (("mode", "numeric mode"), ("machine", "architecture"),
                      ("torch", "torch"), ("blas", "BLAS")):
        if recorded.get(key) != here.get(key):
            return (f"the checkpoint was trained with {what} {recorded.get(key)!r}, this run has "
                    f"{here.get(key)!r}: the pinned mode {MODE} covers x86-64 with the locked "
                    f"torch and its MKL")
    if here["mode"] != MODE or here["machine"] not in ("x86_64", "AMD64"):
        return f"the training ran in numeric mode {here['mode']!r} on {here['machine']}, not {MODE} on x86-64"
    return None
