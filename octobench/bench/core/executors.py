"""Where the benchmark's units run: in this process (``local``, the default) or as Ray tasks on a
cluster (``ray``, the optional extra ``octobench[ray]``; docs/cluster.md).

An executor maps a module-level function over items and yields ``(item, Outcome)`` as each one
finishes, in completion order. The driver alone writes results (the run's store is single-writer),
so what a unit produces does not depend on where it ran. Both executors run every call under
:func:`one_thread` (torch and numba limited to one thread), so a unit's numbers are the same bit
for bit on either executor and with any number of workers.

Decisions:
- A Ray task has one CPU. A worker that dies mid-task (killed, out of memory) is retried by Ray
  up to :data:`RAY_TASK_RETRIES` times; an exception raised by the unit itself is not retried: it
  is that unit's :class:`Outcome` error, reported by the run, and the other units go on.
- ``address`` None starts a private local cluster (``ray.init(address="local")``), sized by
  ``num_cpus`` (None: every CPU); ``"auto"`` or ``HOST:PORT`` joins a running one (``ray start``).
- Ctrl-C (KeyboardInterrupt) in the driver cancels the tasks still pending; what finished before
  is already stored, so ``--resume`` does not redo it.
- Ray workers run in the driver's numeric mode: a driver started in the pinned mode
  (:mod:`octobench.numeric_mode`, what ``octobench train`` and ``sweep`` run in) starts its tasks'
  workers with the mode's environment (``runtime_env``), on a private cluster or a joined one.
"""

from __future__ import annotations

import contextlib
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from octobench import numeric_mode

EXECUTORS = ("local", "ray")
#: Ray retries of a task whose worker process died (not of a task that raised).
RAY_TASK_RETRIES = 3
#: Seconds the driver waits for a task before looking at signals again (Ctrl-C).
WAIT_S = 0.5


class MissingExtraError(RuntimeError):
    """An optional extra is not installed; the message names the pip command that installs it."""


@dataclass(frozen=True)
class Outcome:
    """What one call gave: its ``value``, or the ``error`` it raised (type, message, traceback)."""

    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@contextlib.contextmanager
def threads(numba_threads: int = 1) -> Iterator[None]:
    """torch on one thread and numba on ``numba_threads`` (at most the threads numba started
    with) for the block; restored after."""
    import numba
    import torch

    saved = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(1)
    numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


def one_thread() -> contextlib.AbstractContextManager[None]:
    """torch and numba limited to one thread for the block (restored after)."""
    return threads(1)


def call(fn: Callable[..., Any], args: tuple) -> Outcome:
    """``fn(*args)`` under :func:`one_thread`; an exception becomes the outcome's error."""
    try:
        with one_thread():
            return Outcome(value=fn(*args))
    except Exception as exc:  # noqa: BLE001 - reported per unit, the run goes on
        return Outcome(error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}")


class Executor(Protocol):
    name: str

    def map(self, fn: Callable[..., Any], items: Sequence[Any], args: Callable[[Any], tuple]
            ) -> Iterator[tuple[Any, Outcome]]:
        """``(item, fn(*args(item)))`` for every item, as each finishes."""

    def describe(self) -> dict:
        """What the run manifest records of the executor."""

    def close(self) -> None:
        """Release what the executor started (a private Ray cluster)."""


class LocalExecutor:
    """Every call in this process, one after the other."""

    name = "local"

    def describe(self) -> dict:
        return {"executor": "local"}

    def map(self, fn: Callable[..., Any], items: Sequence[Any], args: Callable[[Any], tuple]
            ) -> Iterator[tuple[Any, Outcome]]:
        for item in items:
            yield item, call(fn, args(item))

    def close(self) -> None:
        pass


class RayExecutor:
    """Every call a Ray task with one CPU, on a private local cluster or a running one."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError as exc:
            raise MissingExtraError("--executor ray needs Ray: pip install 'octobench[ray]' "
                                    f"(import failed: {exc})") from None
        self._ray = ray
        self.address = address
        self._started = not ray.is_initialized()
        if self._started:
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                       "configure_logging": False}
            if address is None:
                ray.init(address="local", num_cpus=num_cpus, **options)
            else:
                ray.init(address=address, **options)
        #: The environment the tasks' workers start with: the pinned mode's if the driver runs in it.
        self.worker_env = numeric_mode.worker_env() if numeric_mode.is_pinned() else {}
        runtime = {"runtime_env": {"env_vars": self.worker_env}} if self.worker_env else {}
        self._remote = ray.remote(num_cpus=1, max_retries=RAY_TASK_RETRIES,
                                  retry_exceptions=False, **runtime)(call)

    def describe(self) -> dict:
        return {"executor": "ray", "address": self.address,
                "cluster_cpus": self._ray.cluster_resources().get("CPU"),
                "worker_env": self.worker_env}

    def map(self, fn: Callable[..., Any], items: Sequence[Any], args: Callable[[Any], tuple]
            ) -> Iterator[tuple[Any, Outcome]]:
        ray = self._ray
        pending = {self._remote.remote(fn, args(item)): item for item in items}
        try:
            while pending:
                # a bounded wait returns to Python now and then, where Ctrl-C can raise
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=WAIT_S)
                if not ready:
                    continue
                item = pending.pop(ready[0])
                try:
                    outcome = ray.get(ready[0])
                except ray.exceptions.RayError as exc:  # the worker died more often than retried
                    outcome = Outcome(error=f"{type(exc).__name__}: {exc}")
                yield item, outcome
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()


def make_executor(name: str = "local", address: str | None = None, num_cpus: int | None = None
                  ) -> LocalExecutor | RayExecutor:
    """The executor ``--executor NAME [--address ADDRESS]`` names."""
    if name == "local":
        if address is not None:
            raise ValueError(f"--address {address!r} is for --executor ray; the local executor "
                             f"runs in this process")
        return LocalExecutor()
    if name == "ray":
        if address is not None and num_cpus is not None:
            raise ValueError(f"--num-cpus {num_cpus} sizes the private cluster --executor ray starts; "
                             f"with --address {address!r} the running cluster has its own CPUs")
        return RayExecutor(address, num_cpus)
    raise ValueError(f"executor = {name!r} is invalid: expected one of {list(EXECUTORS)}")
