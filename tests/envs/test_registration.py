"""Registration on import, as an outside user meets it: a bare ``import octobench`` in a fresh
interpreter fills PettingZoo's registry, and every id builds through ``pettingzoo.make``."""

import json
import subprocess
import sys

import pettingzoo
import pytest
from pettingzoo.test import parallel_seed_test

import octobench

STATIC_IDS = sorted(i for i in octobench.REGISTRY if "dynamic" not in i and "obstacles" not in i)

BARE_IMPORT = """
import json, sys
import octobench, pettingzoo
ids = sorted(octobench.REGISTRY)
report = {"ids": ids, "in_pettingzoo": [i for i in ids if i in pettingzoo.parallel_registry],
          "torch": "torch" in sys.modules, "numba": "numba" in sys.modules}
envs = {i: pettingzoo.make("parallel", i) for i in ids}
report["agents"] = {i: env.possible_agents for i, env in envs.items()}
report["classes"] = sorted({type(env).__name__ for env in envs.values()})
print(json.dumps(report))
"""


@pytest.fixture(scope="module")
def bare_import() -> dict:
    out = subprocess.run([sys.executable, "-c", BARE_IMPORT], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_a_bare_import_registers_every_id_in_pettingzoo_without_loading_torch(bare_import):
    assert bare_import["ids"] == sorted(octobench.REGISTRY) and len(bare_import["ids"]) >= 9
    assert bare_import["in_pettingzoo"] == bare_import["ids"]
    assert not bare_import["torch"] and not bare_import["numba"]


def test_pettingzoo_make_builds_every_id_after_a_bare_import(bare_import):
    assert bare_import["classes"] == ["OctopusParallelEnv"]
    for env_id, agents in bare_import["agents"].items():
        n_arms = octobench.envs.spec(env_id).config().n_arms
        assert agents == [f"arm_{i}" for i in range(n_arms)], env_id


def test_the_pettingzoo_entry_point_is_a_lazy_string():
    spec = pettingzoo.parallel_registry["octobench/forage-2arm-v0"]
    assert spec.entry_point == "octobench.envs.registry:make"


@pytest.mark.parametrize("env_id", STATIC_IDS)
def test_pettingzoos_seed_test_passes(env_id):
    # PettingZoo 1.28 compares every step until the episode ends (1.27 compared one step).
    parallel_seed_test(lambda: pettingzoo.make("parallel", env_id), num_cycles=200)
