"""The settings the campaign of equal budgets trains with (``TUNED``) are the choices of the
committed tuning sweeps (docs/protocol.md 7.2), for every id of the campaign."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from baselines import ppo_settings
from octobench.bench.baselines import EQUAL_BUDGET_IDS
from octobench.bench.commands.summary import tuning_cells
from octobench.integrations import benchmarl

RESULTS = Path(__file__).resolve().parents[2] / "results"
#: baseline -> its TUNED entries, keyed like ``(name, env_id)``.
TUNED = {**{(policy, env_id): s for (policy, env_id), s in ppo_settings.TUNED.items()},
         **{(f"benchmarl-{algorithm}", env_id): s for (algorithm, env_id), s in benchmarl.TUNED.items()}}


@pytest.mark.parametrize("run_id", ["sweep-v1-tuning-ppo-central", "sweep-v1-tuning-ppo-decentral",
                                    "sweep-v1-tuning-benchmarl"])
def test_tuned_settings_are_the_committed_tuning_sweeps_choices(run_id):
    cells = tuning_cells(run_id, RESULTS)
    settings = {t["name"]: t["settings"]
                for t in json.loads((RESULTS / run_id / "manifest.json").read_text())["trainings"]}
    chosen = cells[cells["chosen"]]
    assert len(chosen) == chosen["baseline"].nunique() >= 1 and (cells.groupby("baseline").size() == 4).all()
    for row in chosen.itertuples():
        for env_id in EQUAL_BUDGET_IDS:
            assert TUNED[row.baseline, env_id] == settings[row.policy], (row.baseline, env_id)
