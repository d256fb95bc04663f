"""The paper's reflex experiment, open loop (docs/model.md 6): recorded *reach
all* batches replayed in dynamic physics, each with one obstacle in its way, without and with the
sensory reflex.

The protocol is the one of the authors' public code (docs/model.md 6, "How the authors measured
it"): per reach (one arm's *reach all* over its targets in W), one cylinder perpendicular to the
arm's plane, so the plane cuts a circle (a :data:`~octobench.sim.CIRCLE` section row), of radius
uniform in ``radius_range`` (L0), with its centre at the last target's distance from the base
plus U(0, :data:`BEYOND`) L0, at an angle from the substrate uniform between 0 and that target's
elevation: across the sweep of the distal part towards it. Capture is counted per target: no
crawls, no hidden food, no retries.

- **Decision: the last target** is the one *reach all* attempts last, in its greedy order
  (:func:`greedy_sequence`, the order of :meth:`~octobench.control.primitives.Reacher.static`
  and ``dynamic``, which depends on the NN-ES queries only).
- **Decision: a lost target** is one the arm captures without the obstacle and misses with it
  (reflex off); it is **recovered** when the reflex captures it. A **stuck** target is a lost
  one whose reach touched the obstacle; it is **final-shape blocked** when the static shape of
  the activation commanded for it overlaps the obstacle's section (:func:`shape_overlaps`, the
  node radii included), else **path-only**.
- **Decision: no cylinder across the resting arm** (``clear_rest``, the default). The protocol's
  angle can be near 0, which puts the cylinder where the straight arm lies: the arm starts
  inside a rigid body. Of 1,815 reaches (50 episodes, seed 0) 229 did, and those were the 195
  reaches that diverged with the obstacle (every divergence; docs/model.md 6). Such a cylinder
  is redrawn (up to :data:`REST_REDRAWS` times), as the env's obstacles float above the resting
  arm; a reach whose last target is too low for any clear cylinder is left out (counted).

This module holds the geometry and the physics; the recording of the reaches from a trained
policy, the statistics and the command are in :mod:`octobench.studies.reach_replay`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from octobench.control.cost import activation_increase
from octobench.control.primitives import Reacher
from octobench.control.sections import shape_overlaps
from octobench.sim import CIRCLE, ArmBatch, SimulationDivergedError, static_map
from octobench.tasks.obstacles import BEYOND

#: Default radius range of the cylinders (L0), the authors' 0.025-0.05.
RADIUS_RANGE = (0.025, 0.05)
#: Most redraws of a cylinder that lies across the resting arm (:func:`place_obstacles`).
REST_REDRAWS = 100
#: Conditions of the replay, in the order of :attr:`Replay.captured`.
CONDITIONS = ("no obstacle", "obstacle", "obstacle + reflex")


class Reaches(NamedTuple):
    """R recorded *reach all* batches, one arm each, padded to M targets."""

    targets: np.ndarray
    """(R, M, 2) (forward, height) in the arm's frame (L0)."""
    valid: np.ndarray
    """(R, M) bool, False for padding; every row has at least one target."""
    episode: np.ndarray
    """(R,) the episode (seed index) each was recorded in."""


class Physics(NamedTuple):
    """The dynamic-physics settings of :meth:`Reacher.dynamic`."""

    capture_radius: float
    budget_s: float
    settle_speed: float
    reflex_increase: float
    reflex_time: float


class Replay(NamedTuple):
    """The outcome of :func:`replay`."""

    sections: np.ndarray
    """(R, 1, 5) each reach's obstacle, a circle row in its arm frame (L0)."""
    last: np.ndarray
    """(R,) the item attempted last."""
    activations: np.ndarray
    """(R, M, 3, N-1) the activation commanded for each target (zeros for padding)."""
    captured: np.ndarray
    """(3, R, M) bool per condition of :data:`CONDITIONS`."""
    touched: np.ndarray
    """(2, R) bool: the reach touched the obstacle (reflex off, on)."""
    diverged: np.ndarray
    """(3, R) bool: the simulation of that reach diverged (counted as captured nothing)."""
    final_blocked: np.ndarray
    """(R, M) bool: the static shape for the target overlaps the obstacle."""
    on_rest: np.ndarray
    """(R,) bool: the obstacle overlaps the straight resting arm (the protocol allows it; all
    False with :func:`replay`'s ``clear_rest``)."""
    kept: np.ndarray
    """(R0,) bool over the reaches given: those replayed (the R above). With ``clear_rest`` a
    reach whose target is too low for any cylinder clear of the resting arm is left out."""

    @property
    def lost(self) -> np.ndarray:
        """(R, M) captured without the obstacle, missed with it (reflex off)."""
        return self.captured[0] & ~self.captured[1]

    @property
    def stuck(self) -> np.ndarray:
        """(R, M) lost with the obstacle touched."""
        return self.lost & self.touched[0][:, None]


def greedy_sequence(reacher: Reacher, targets: np.ndarray, valid: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """*reach all*'s greedy order, as :meth:`Reacher.static` takes it: (R, M) the step at which
    each item is attempted (-1 for padding) and (R, M, 3, N-1) the activation commanded for it."""
    n, m = valid.shape
    alpha = np.zeros((n, 3, reacher.arm.n_voronoi))
    step = np.full((n, m), -1, dtype=np.int64)
    commanded = np.zeros((n, m, 3, reacher.arm.n_voronoi))
    remaining = valid.copy()
    k = 0
    while remaining.any():
        a, i = np.nonzero(remaining)
        new = reacher.query(targets[a, i], alpha[a])
        cost = activation_increase(new, alpha[a], reacher.weights)
        order = np.lexsort((i, cost, a))              # by arm, then cost, then item (ties)
        first = order[np.r_[True, a[order][1:] != a[order][:-1]]]
        a, i = a[first], i[first]
        alpha[a], remaining[a, i] = new[first], False
        step[a, i], commanded[a, i] = k, new[first]
        k += 1
    return step, commanded


def place_obstacles(targets: np.ndarray, last: np.ndarray, rng: np.random.Generator,
                    radius_range: tuple[float, float] = RADIUS_RANGE,
                    rest_radius: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(R, 1, 5) one circle section per reach (the module docstring's protocol) for the item
    ``last`` (R,) of ``targets`` (R, M, 2), three uniforms per reach from ``rng``, in order, and
    (R,) bool: the circle is clear of the resting arm. With ``rest_radius`` (N+1,) (the node
    radii, L0), a circle that overlaps the straight resting arm is redrawn, three uniforms again
    for each such reach in order, up to :data:`REST_REDRAWS` times (a target too low for any
    circle to pass above the arm stays across it, flagged); without, every circle is kept."""
    lo, hi = radius_range
    if not 0.0 < lo <= hi:
        raise ValueError(f"radius_range = {radius_range!r} is invalid: expected 0 < LO <= HI (L0)")
    target = targets[np.arange(len(last)), last]
    out = np.zeros((len(last), 1, 5))
    out[:, 0, 0] = CIRCLE
    redo = np.ones(len(last), dtype=bool)
    for _ in range(1 + (REST_REDRAWS if rest_radius is not None else 0)):
        u = rng.uniform(size=(int(redo.sum()), 3))
        distance = np.hypot(target[redo, 0], target[redo, 1]) + BEYOND * u[:, 0]
        angle = np.arctan2(target[redo, 1], target[redo, 0]) * u[:, 1]
        out[redo, 0, 1] = distance * np.cos(angle)
        out[redo, 0, 2] = distance * np.sin(angle)
        out[redo, 0, 3] = lo + (hi - lo) * u[:, 2]
        redo = (np.zeros(len(last), dtype=bool) if rest_radius is None
                else on_resting_arm(out[:, 0], rest_radius))
        if not redo.any():
            break
    return out, ~redo


def on_resting_arm(sections: np.ndarray, node_radius: np.ndarray) -> np.ndarray:
    """(R,) bool: the section (R, 5) overlaps the straight resting arm (node radii (N+1,), L0)."""
    rest = np.zeros((len(sections), 2, len(node_radius)))
    rest[:, 0] = np.linspace(0.0, 1.0, len(node_radius))
    return shape_overlaps(rest, node_radius, sections)


def replay(reacher: Reacher, reaches: Reaches, physics: Physics, seed: int = 0,
           radius_range: tuple[float, float] = RADIUS_RANGE, chunk: int = 64,
           clear_rest: bool = True) -> Replay:
    """Place the obstacles (``seed``; with ``clear_rest``, none across the resting arm) and run
    every reach in the three :data:`CONDITIONS`, by :meth:`Reacher.dynamic` on ``chunk``
    reaches at a time."""
    step, commanded = greedy_sequence(reacher, reaches.targets, reaches.valid)
    last = step.argmax(axis=1)
    length = reacher.arm.length
    radius = reacher.params.node_radius / length
    sections, clear = place_obstacles(reaches.targets, last, np.random.default_rng(seed),
                                      radius_range, radius if clear_rest else None)
    if clear_rest:  # a reach whose target is too low for a clear cylinder is left out
        reaches = Reaches(*(a[clear] for a in reaches))
        commanded, last, sections = commanded[clear], last[clear], sections[clear]
    n, m = reaches.valid.shape
    captured = np.zeros((3, n, m), dtype=bool)
    touched = np.zeros((2, n), dtype=bool)
    diverged = np.zeros((3, n), dtype=bool)
    for c, (obstacles, reflex) in enumerate(((None, False), (sections, False), (sections, True))):
        for start in range(0, n, chunk):
            rows = np.arange(start, min(n, start + chunk))
            _run(reacher, reaches, physics, rows, obstacles, reflex, captured[c], diverged[c],
                 touched[c - 1] if c else None)
    shapes = static_map(reacher.params, commanded.reshape(n * m, 3, -1)).centreline / length
    final = shape_overlaps(shapes.reshape(n, m, 2, -1), radius,
                           np.broadcast_to(sections, (n, m, 5))) & reaches.valid
    on_rest = on_resting_arm(sections[:, 0], radius)
    return Replay(sections, last, commanded, captured, touched, diverged, final, on_rest, clear)


def _run(reacher: Reacher, reaches: Reaches, physics: Physics, rows: np.ndarray,
         obstacles: np.ndarray | None, reflex: bool, captured: np.ndarray, diverged: np.ndarray,
         touched: np.ndarray | None) -> None:
    """Reacher.dynamic on ``rows``. A divergence is one reach's: flagged by the reacher's
    ``diverged`` where it has one, else found by halving the rows until it is one reach's."""
    try:
        out = reacher.dynamic(reaches.targets[rows], reaches.valid[rows], physics.capture_radius,
                              physics.budget_s, physics.settle_speed,
                              None if obstacles is None else obstacles[rows], reflex,
                              physics.reflex_increase, physics.reflex_time)
    except SimulationDivergedError:
        if len(rows) == 1:
            diverged[rows] = True
            return
        half = len(rows) // 2
        for part in (rows[:half], rows[half:]):
            _run(reacher, reaches, physics, part, obstacles, reflex, captured, diverged, touched)
        return
    captured[rows] = out.captured & reaches.valid[rows]
    flagged = getattr(out, "diverged", None)  # a Reacher that fails a diverging arm alone
    if flagged is not None:
        diverged[rows] |= flagged
    if touched is not None and out.contact is not None:
        touched[rows] = out.contact.encounters > 0


# ---- the reflex-demo strip ------------------------------------------------------------------
def demo_reach(result: Replay, reaches: Reaches, step: np.ndarray) -> tuple[int, int] | None:
    """(reach, item) of a stuck, path-only target the reflex captured, preferring one attempted
    first (so a motor step from the straight arm shows it whole); None if there is none."""
    good = result.stuck & ~result.final_blocked & result.captured[2]
    if not good.any():
        return None
    first = good & (step == 0)
    r, i = np.argwhere(first if first.any() else good)[0]
    return int(r), int(i)


def demo_strip(reacher: Reacher, target: np.ndarray, activation: np.ndarray, section: np.ndarray,
               physics: Physics, duration_s: float = 4.0, frames: int = 6) -> Figure:
    """Two arms from straight for one motor step towards ``target`` (2,) with ``activation``
    (3, N-1) and the circle ``section`` (5,) (L0), reflex off (top row) and on (bottom row):
    their shapes at ``frames`` instants over ``duration_s``."""
    arm, length = reacher.arm, reacher.arm.length
    batch = ArmBatch(arm, 2)
    rows = section[None].copy()
    rows[:, 1:] *= length
    batch.set_obstacles(rows)
    batch.set_reflex(True, physics.reflex_increase, physics.reflex_time, indices=[1])
    batch.set_activations(np.repeat(activation[None], 2, axis=0))
    times = np.linspace(0.0, duration_s, frames)
    figure = Figure(figsize=(2.2 * frames, 4.8), dpi=90)
    axes = figure.subplots(2, frames, sharex=True, sharey=True)
    captured = np.zeros(2, dtype=bool)
    now, sample = 0.0, 0.05
    for k, t in enumerate(times):
        while now < t - 1e-9:  # capture is checked every ``sample`` s between the frames
            dt = min(sample, t - now)
            batch.advance(dt)
            now += dt
            tips = batch.tip_positions / length
            captured |= np.hypot(*(tips - target).T) <= physics.capture_radius
        shapes = batch.centrelines / length
        for row in range(2):
            ax = axes[row, k]
            ax.add_patch(Circle(section[1:3], section[3], color="#888888"))
            ax.plot(*target, "*", color="#d62728", ms=10)
            ax.plot(shapes[row, 0], shapes[row, 1], color="#1f77b4" if row else "#ff7f0e", lw=2.5,
                    solid_capstyle="round")
            ax.set_aspect("equal", adjustable="box")
            ax.set(xlim=(-0.2, 1.2), ylim=(-0.3, 1.0))
            note = ", captured" if captured[row] else ""
            ax.set_title(f"reflex {'on' if row else 'off'}, t = {t:.1f} s{note}", fontsize=8)
    for row in range(2):
        axes[row, 0].set_ylabel("height (L0)")
    for ax in axes[1]:
        ax.set_xlabel("forward (L0)")
    figure.tight_layout()
    return figure


def capture_box_figure(per_episode: np.ndarray) -> Figure:
    """Box plot of capture (%) per condition over episodes, ``per_episode`` (3, E) fractions."""
    figure = Figure(figsize=(5.0, 4.0), dpi=100)
    ax = figure.subplots()
    data = [100.0 * row[~np.isnan(row)] for row in per_episode]
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(CONDITIONS) + 1), CONDITIONS)
    ax.set_ylabel("targets captured per episode (%)")
    ax.set_ylim(-2, 102)
    ax.set_title("reach all, open loop, one cylinder per reach")
    figure.tight_layout()
    return figure


def nan_fraction(numerator: float, denominator: float) -> float:
    """numerator / denominator, NaN for 0 / 0."""
    return float(numerator) / denominator if denominator else math.nan
