"""Registration on import, as an outside user meets it: a bare ``import octobench`` in a fresh
interpreter fills PettingZoo's registry, and every id builds through ``pettingzoo.make``."""

import json
import subprocess
import sys

import pettingzoo
import pytest
from pettingzoo.test import parallel_seed_test

import octobench
from octobench.envs import LegacyIdWarning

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


def _release_registry(monkeypatch, current: str) -> dict:
    """The built-in ids as they register with ``CURRENT_RELEASE = current``."""
    from octobench.envs import registry

    monkeypatch.setattr(registry, "REGISTRY", {})
    monkeypatch.setattr(registry, "CURRENT_RELEASE", current)
    monkeypatch.setattr(registry.pettingzoo, "register", lambda *args, **kwargs: None)
    registry._register_defaults()
    return registry.REGISTRY


@pytest.mark.parametrize("current", ["v0", "v1"])
def test_a_release_is_benchmarked_and_the_ones_before_it_are_legacy(monkeypatch, current):
    specs = _release_registry(monkeypatch, current)
    legacy = {i: s.superseded_by for i, s in specs.items() if s.superseded_by}
    benchmarked = {i for i, s in specs.items() if s.benchmarked}
    figure = {i for i, s in specs.items() if s.figure_labels}
    if current == "v0":
        assert not legacy and all(i.endswith("-v0") for i in benchmarked)
        assert figure == {"octobench/forage-4arm-v0", "octobench/forage-4arm-dynamic-v0",
                          *(f"octobench/forage-4arm-obstacles{r}-v{v}" for r in ("", "-reflex")
                            for v in (0, 1))}
        return
    assert benchmarked == {"octobench/forage-1arm-e2e-v0", *(
        f"octobench/forage-{t}-v1" for t in ("1arm", "2arm", "4arm", "8arm", "2arm-sparse"))}
    assert set(legacy) == {i for i in specs if i != "octobench/forage-1arm-e2e-v0"
                           and (i.endswith("-v0") or "obstacles" in i and i.endswith("-v1"))}
    for old, new in legacy.items():     # the successor is registered, of the same kind
        assert new in specs and not specs[new].superseded_by, old
        assert specs[new].scenario == specs[old].scenario, old
        assert specs[new].config().physics == specs[old].config().physics, old
        assert specs[new].config().reflex == specs[old].config().reflex, old
    assert not benchmarked & set(legacy) and not figure & set(legacy)
    assert all(specs[i].policies_from.endswith("-v1") for i in figure if specs[i].policies_from)


def test_a_legacy_id_warns_once_when_it_is_built(monkeypatch):
    specs = _release_registry(monkeypatch, "v1")
    from octobench.envs import registry

    monkeypatch.setattr(registry, "_WARNED_LEGACY", set())
    with pytest.warns(LegacyIdWarning, match="forage-2arm-v0 is a legacy id.*forage-2arm-v1"):
        registry.make("octobench/forage-2arm-v0")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        registry.make("octobench/forage-2arm-v0")      # once a process
        registry.make("octobench/forage-2arm-v1")      # a current id: no warning
    assert specs["octobench/forage-2arm-v0"].config().nnes_weights == "nnes-v0"
    assert specs["octobench/forage-2arm-v1"].config().nnes_weights == "nnes-v1"


def test_the_v1_obstacle_ids_keep_numpys_arctangent_and_v2_takes_the_fixed_order_one():
    v1 = octobench.envs.spec("octobench/forage-4arm-obstacles-v1").config()
    v2 = octobench.envs.spec("octobench/forage-4arm-obstacles-v2").config()
    assert (v1.obstacle_angles, v2.obstacle_angles) == ("numpy", "fixed-order")
    assert (v1.nnes_weights, v2.nnes_weights) == ("nnes-v0", "nnes-v1")
    import dataclasses

    assert dataclasses.replace(v1, obstacle_angles="fixed-order", nnes_weights="nnes-v1") == v2
