"""``octobench check``: CI regression on metrics.

Re-evaluates the deterministic baselines (random with its seeded generator, greedy, q-policy)
and every shipped checkpoint on a fixed subset of episodes (seeds 0..CHECK_EPISODES-1 of the
static benchmark ids) and compares the per-unit means with ``leaderboards/reference.json``.
Every metric outside its tolerance is named and the command exits non-zero.

Tolerances: the evaluation is deterministic, so on the machine that wrote the references the
figures repeat exactly; the tolerances absorb float differences between BLAS builds, which can
flip a rare capture at the radius. ``--update`` rewrites the references (commit them with the
change that moved them, and say why).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from octobench.bench.metrics import long_format
from octobench.bench.results import atomic_write_text
from octobench.bench.runner import DEFAULT_ENVS, BenchConfig, evaluate, units

CHECK_EPISODES = 20
REFERENCE = Path("leaderboards") / "reference.json"
#: metric -> (absolute tolerance, relative tolerance); a value passes within either.
TOLERANCES = {"food_collected_pct": (1.0, 0.0), "net_energy": (0.5, 0.02),
              "steps_per_food": (0.1, 0.02), "muscle_energy": (0.5, 0.02)}


def current_values() -> dict[str, dict[str, float]]:
    """unit key "env|policy|seed" -> metric -> mean over the check episodes (NaN skipped)."""
    config = BenchConfig(envs=DEFAULT_ENVS, episodes=CHECK_EPISODES)
    todo, _ = units(config)
    out = {}
    for unit in todo:
        df = long_format(evaluate(unit, config.episode_seeds, batch_size=CHECK_EPISODES))
        key = f"{unit.env_id}|{unit.policy}|{unit.train_seed}"
        out[key] = {m: _nanmean(df[df["metric"] == m]["value"].to_numpy()) for m in TOLERANCES}
    return out


def _nanmean(values: np.ndarray) -> float:
    """Mean of the finite values; NaN when there are none (e.g. steps per food of a policy that
    never collects)."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def _within(reference: float, value: float, tolerance: tuple[float, float]) -> bool:
    if math.isnan(reference) or math.isnan(value):
        return math.isnan(reference) and math.isnan(value)
    absolute, relative = tolerance
    return abs(value - reference) <= max(absolute, relative * abs(reference))


def check(update: bool = False, reference: Path = REFERENCE) -> tuple[str, bool]:
    """(report, passed). With ``update`` the references are rewritten from this run."""
    now = current_values()
    if update:
        atomic_write_text(reference, json.dumps({"episodes": CHECK_EPISODES, "units": now},
                                                indent=2, sort_keys=True) + "\n")
        return f"wrote {len(now)} units to {reference}", True
    if not reference.is_file():
        return f"{reference} is missing; create it with `octobench check --update`", False
    stored = json.loads(reference.read_text())["units"]
    lines, drifted = [], []
    for key in sorted(set(stored) | set(now)):
        if key not in now or key not in stored:
            drifted.append(f"{key}: {'no longer evaluated' if key not in now else 'no reference'}")
            continue
        for metric, tol in TOLERANCES.items():
            ref, val = stored[key][metric], now[key][metric]
            ok = _within(ref, val, tol)
            lines.append(f"{'ok   ' if ok else 'DRIFT'} {key:<50} {metric:<20} ref {ref:10.4f} "
                         f"now {val:10.4f}")
            if not ok:
                drifted.append(f"{key} {metric}: {ref:.4f} -> {val:.4f} (tolerance {tol})")
    summary = (f"{len(now)} units, {len(lines)} metrics checked on {CHECK_EPISODES} episodes: "
               + ("all within tolerance" if not drifted else f"{len(drifted)} drifted:"))
    return "\n".join([*lines, summary, *drifted]), not drifted
