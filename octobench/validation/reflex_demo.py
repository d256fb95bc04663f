"""``octobench render reflex-demo``: one arm reaching past an obstacle, without and with the
sensory reflex, side by side (the paper's Fig. 4arm-demo a/c; docs/model.md 6).

Both arms get the same NN-ES activation for the same target, behind the same circular section,
and run together in one :class:`~octobench.sim.ArmBatch`: the left one has the reflex off and
gets stuck, the right one slides past and captures the target. The default scenario is the fixed
one of ``tests/sim/test_contact.py``. One frame per ``frame_s`` of simulated time.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from octobench.animation import SUFFIXES, write_frames
from octobench.control.artifacts import default_controller
from octobench.control.inference import NNESQuery
from octobench.sim import ArmBatch, ArmConfig

TARGET = (0.5, 0.5)
"""Target in the arm frame (L0)."""
OBSTACLE = (0.8, 0.28, 0.1)
"""Circle (forward, height, radius) in L0."""
REFLEX_INCREASE, REFLEX_MUSCLE_TIME = 0.5, 0.5
CAPTURE_RADIUS = 0.05


def render_reflex_demo(out: Path, duration_s: float = 5.0, frame_s: float = 0.05,
                       fps: float = 20.0) -> dict[str, object]:
    """Write the GIF/MP4 and return what happened to each arm."""
    out = Path(out)
    if out.suffix.lower() not in SUFFIXES:
        raise ValueError(f"out = {str(out)!r} has suffix {out.suffix!r}: expected one of {SUFFIXES}")
    arm = ArmConfig()
    length = arm.length
    alpha = NNESQuery(default_controller(arm))(np.array([TARGET]), np.zeros((1, 3, arm.n_voronoi)))
    batch = ArmBatch(arm, 2)
    batch.set_obstacles(np.array([[1.0, OBSTACLE[0] * length, OBSTACLE[1] * length,
                                   OBSTACLE[2] * length, 0.0]]))
    batch.set_reflex(True, REFLEX_INCREASE, REFLEX_MUSCLE_TIME, indices=[1])
    batch.set_activations(np.repeat(alpha, 2, axis=0))
    figure, lines, texts = _figure()
    canvas = FigureCanvasAgg(figure)
    captured = np.zeros(2, dtype=bool)
    reflex_steps = np.zeros(2)
    frames, start = [], time.perf_counter()
    for k in range(int(round(duration_s / frame_s)) + 1):
        if k:
            batch.reset_contact_stats()
            batch.advance(frame_s)
            stats = batch.contact_stats
            reflex_steps += stats["reflex_steps"]
        tips = batch.tip_positions / length
        captured |= np.hypot(*(tips - np.array(TARGET)).T) <= CAPTURE_RADIUS
        shapes = batch.centrelines / length
        touching = batch.contact_forces().any(axis=(1, 2))
        for i in range(2):
            lines[i].set_data(shapes[i, 0], shapes[i, 1])
            state = "captured" if captured[i] else ("touching" if touching[i] else "")
            texts[i].set_text(f"t = {k * frame_s:.2f} s   {state}")
        canvas.draw()
        frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    write_frames(out, frames, fps)
    return {"out": str(out), "frames": len(frames), "wall_s": round(time.perf_counter() - start, 2),
            "captured_without_reflex": bool(captured[0]), "captured_with_reflex": bool(captured[1]),
            "reflex_fired": bool(reflex_steps[1] > 0)}


def _figure():
    figure = Figure(figsize=(8.0, 4.0), dpi=80)
    axes, lines, texts = [], [], []
    for i, title in enumerate(("reflex off: stuck", "reflex on: slides past")):
        ax = figure.add_subplot(1, 2, i + 1)
        ax.set(xlim=(-0.2, 1.2), ylim=(-0.3, 1.0), title=title)
        ax.set_aspect("equal", adjustable="box")
        ax.add_patch(Circle(OBSTACLE[:2], OBSTACLE[2], color="#888888"))
        ax.plot(*TARGET, "*", color="#d62728", ms=12)
        ax.plot([0.0], [0.0], "s", color="black", ms=5)
        ax.set_xlabel("forward (L0)")
        lines.append(ax.plot([], [], color="#1f77b4" if i else "#ff7f0e", lw=3,
                             solid_capstyle="round")[0])
        texts.append(ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=9))
        axes.append(ax)
    axes[0].set_ylabel("height (L0)")
    figure.tight_layout()
    return figure, lines, texts
