"""The portability test's units: re-evaluate them and count the records that differ from the
committed ones (wall time aside). Run as ``python -m tests.portability.units`` in a process whose
environment forces a code path; prints one JSON object, unit name -> differing records."""

from __future__ import annotations

import json
import sys

import numpy as np

from octobench.bench.core.runner import eval_unit, evaluate
from octobench.bench.report.leaderboard import committed_run

#: (env id, policy, training seed, episode seeds, batch size), compared with the records of the
#: committed run behind the policy's leaderboard row (``committed_run``). Static units as the
#: leaderboard run evaluated them (episodes 0-99 in one batch: sampled policies draw from one
#: generator per batch); the simulator's units on a few greedy episodes (greedy is batch-
#: independent): dynamic, an obstacle met and overcome with the reflex (v0 and v1 layouts).
UNITS = (
    ("octobench/forage-1arm-v0", "random", -1, range(100), 100),
    ("octobench/forage-2arm-v0", "q-policy", -1, range(100), 100),
    ("octobench/forage-4arm-v0", "greedy", -1, range(100), 100),
    ("octobench/forage-4arm-v0", "ppo-central", 0, range(100), 100),
    ("octobench/forage-2arm-v0", "ppo-decentral", 1, range(100), 100),
    ("octobench/forage-1arm-e2e-v0", "e2e", 1, range(100), 100),
    ("octobench/forage-2arm-v0", "benchmarl-mappo", 0, range(100), 100),
    ("octobench/forage-2arm-v0", "benchmarl-qmix", 0, range(100), 100),
    ("octobench/forage-4arm-dynamic-v0", "greedy", -1, (0,), 1),
    ("octobench/forage-4arm-obstacles-reflex-v0", "greedy", -1, (1,), 1),
    ("octobench/forage-4arm-obstacles-reflex-v1", "greedy", -1, (0,), 1),
)
IGNORED = ("wall_time_s",)


def committed(env_id: str, policy: str, seed: int) -> dict[int, dict]:
    path = (committed_run(env_id, policy) / "episodes"
            / f"{env_id.replace('/', '__')}__{policy}__seed{seed}.jsonl")
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    return {row["episode_seed"]: row for row in rows if "episode_seed" in row}  # not the end mark


def same(got: dict, want: dict) -> bool:
    """Every field but :data:`IGNORED` equal, bit for bit (NaN equals NaN; 3 equals 3.0)."""
    keys = set(got) - set(IGNORED)
    if keys != set(want) - set(IGNORED):
        return False
    return all(np.float64(got[k]).tobytes() == np.float64(want[k]).tobytes()
               if isinstance(got[k], (int, float)) else got[k] == want[k] for k in keys)


def main(selected: list[str]) -> dict[str, int]:
    differing = {}
    for env_id, policy, seed, episodes, batch in UNITS:
        name = f"{env_id}|{policy}|{seed}"
        if selected and name not in selected:
            continue
        want = committed(env_id, policy, seed)
        got = evaluate(eval_unit(policy, env_id, seed=max(seed, 0)), list(episodes), batch)
        differing[name] = sum(not same(r, want[r["episode_seed"]]) for r in got)
    return differing


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1:])))
