"""Errors raised by the simulator."""

from __future__ import annotations


class SimulationDivergedError(RuntimeError):
    """The explicit integrator left the physical regime (non-finite state or a strain bound).

    Attributes name what diverged so a caller can report or recover: ``arm`` (batch index),
    ``time`` (simulated seconds since the arm's reset), ``quantity`` and ``value``. The batch is
    restored to its state before the failing ``advance`` call.
    """

    def __init__(self, arm: int, time: float, quantity: str, value: float, detail: str = ""):
        self.arm, self.time, self.quantity, self.value = arm, time, quantity, value
        super().__init__(
            f"simulation diverged: arm {arm} at t = {time:.6g} s, {quantity} = {value:.6g}. {detail}"
        )
