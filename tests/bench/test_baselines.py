"""The baseline protocol and registry (octobench/bench/core/baselines.py): entry point discovery,
duplicates, broken plugins, spec validation, the checkpoint layout and name resolution."""

from __future__ import annotations

import importlib.metadata
import sys

import numpy as np
import pytest

from baselines.registry import baseline_specs
from octobench.bench.core import baselines
from octobench.bench.core.baselines import (
    ENTRY_POINT_GROUP,
    BaselineRegistry,
    BaselineSpec,
    PluginError,
    installed_entry_points,
)
from octobench.bench.core.outside import resolve

ONE = "octobench/forage-1arm-v0"
#: octobench's own baselines, in order: the specs its entry point's target returns.
OCTOBENCH_BASELINES = [spec.name for spec in baseline_specs()]


class CrawlPolicy:
    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.ones(np.shape(observations)[:2], dtype=np.int64)


def _spec(name: str) -> BaselineSpec:
    return BaselineSpec(name=name, description="crawls", supports=lambda info: True,
                        build=lambda info, checkpoint, seed: CrawlPolicy())


# entry point targets (this module is importable as tests.bench.test_baselines)
def crawl_specs():
    return [_spec("crawl")]


def other_crawl_specs():
    return [_spec("crawl")]


def failing_specs():
    raise RuntimeError("the plugin's own bug")


def not_specs():
    return ["crawl"]


def _ep(name: str, target: str) -> importlib.metadata.EntryPoint:
    return importlib.metadata.EntryPoint(name, f"{__name__}:{target}", ENTRY_POINT_GROUP)


def test_octobench_registers_its_baselines_through_its_entry_point():
    points = [ep for ep in installed_entry_points() if ep.name == "baselines"]
    assert [ep.value for ep in points] == ["baselines.registry:baseline_specs"]
    assert {"random", "greedy", "q-policy", "ppo-central", "ppo-decentral"} <= set(OCTOBENCH_BASELINES)
    assert list(BaselineRegistry().specs()) == OCTOBENCH_BASELINES
    assert list(baselines.registered()) == OCTOBENCH_BASELINES


def test_discovery_waits_for_the_first_consultation():
    loaded = []

    def entry_points():
        loaded.append(True)
        return [_ep("mine", "crawl_specs")]

    registry = BaselineRegistry(entry_points=entry_points)
    assert loaded == []
    assert list(registry.specs()) == ["crawl"] and loaded == [True]
    registry.baseline("crawl")
    assert loaded == [True]   # once


def test_a_name_registered_twice_raises_naming_both_plugins():
    registry = BaselineRegistry(entry_points=lambda: [_ep("first", "crawl_specs"),
                                                      _ep("second", "other_crawl_specs")])
    with pytest.raises(ValueError) as err:
        registry.specs()
    message = str(err.value)
    assert "'crawl'" in message and "'first'" in message and "'second'" in message


def test_registering_a_plugin_name_by_hand_raises():
    registry = BaselineRegistry(entry_points=lambda: [_ep("mine", "crawl_specs")])
    with pytest.raises(ValueError, match="already registered by plugin 'mine'"):
        registry.register(_spec("crawl"))


@pytest.mark.parametrize(("target", "match"), [
    ("failing_specs", "RuntimeError: the plugin's own bug"),
    ("not_specs", "expected BaselineSpec objects"),
    ("no_such_function", "AttributeError"),
])
def test_a_broken_plugin_raises_naming_it(target, match):
    registry = BaselineRegistry(entry_points=lambda: [_ep("good", "crawl_specs"), _ep("broken", target)])
    with pytest.raises(PluginError, match=match) as err:
        registry.specs()
    assert "'broken'" in str(err.value) and f"{__name__}:{target}" in str(err.value)
    # nothing half-registered, and the next consultation raises again
    with pytest.raises(PluginError):
        registry.specs()


def test_a_plugin_module_that_does_not_import_raises_naming_it():
    point = importlib.metadata.EntryPoint("gone", "no_such_package.plugin:specs", ENTRY_POINT_GROUP)
    with pytest.raises(PluginError, match="'gone'.*ModuleNotFoundError"):
        BaselineRegistry(entry_points=lambda: [point]).specs()


@pytest.mark.parametrize("name", ["with:colon", "", "has space", "-leading"])
def test_registered_names_are_plain(name):
    registry = BaselineRegistry(entry_points=lambda: [])
    with pytest.raises(ValueError, match="name"):
        registry.register(_spec(name) if name else BaselineSpec(
            name=name, description="", supports=len, build=len))


def test_a_spec_names_its_bad_fields():
    with pytest.raises(ValueError, match="build"):
        BaselineSpec(name="x", description="", supports=lambda info: True, build=None)
    with pytest.raises(ValueError, match="checkpoints"):
        BaselineSpec(name="x", description="", supports=lambda info: True, build=len,
                     train=lambda **kwargs: None)


def test_checkpoint_layout(tmp_path):
    spec = BaselineSpec(name="mine", description="", supports=lambda info: True, build=len,
                        checkpoints=tmp_path)
    assert spec.trains and not _spec("x").trains
    assert spec.checkpoint_path(ONE, 3) == tmp_path / "mine" / "forage-1arm-v0" / "seed_3.pt"
    assert spec.shipped_seeds(ONE) == []
    spec.checkpoint_dir(ONE).mkdir(parents=True)
    for name in ("seed_2.pt", "seed_10.pt", "seed_2.json", "notes.pt"):
        (spec.checkpoint_dir(ONE) / name).write_bytes(b"")
    assert spec.shipped_seeds(ONE) == [2, 10]
    with pytest.raises(ValueError, match="not trained"):
        _spec("x").checkpoint_dir(ONE)


def test_resolve_takes_names_and_import_paths():
    assert resolve("greedy") is baselines.baseline("greedy")
    outside = resolve(f"{__name__}:CrawlPolicy")
    assert outside.name == f"{__name__}:CrawlPolicy" and not outside.trains
    with pytest.raises(KeyError, match="module:factory"):
        resolve("greedier")
    with pytest.raises(KeyError, match="no ':'"):
        resolve("my_package.policies.make")


def test_the_registry_is_consulted_only_through_bench_modules():
    """bench imports no baseline module by name: a fresh interpreter that imports the runner and
    the commands has not loaded ``baselines`` until the registry is consulted."""
    import subprocess

    code = ("import sys; import octobench.bench.core.runner; "
            "from octobench.bench.commands import boards, check, run, summary, sweep, train; "
            "assert not any(m == 'baselines' or m.startswith('baselines.') for m in sys.modules), "
            "sorted(m for m in sys.modules if m.startswith('baselines')); "
            "from octobench.bench.core.baselines import registered; registered(); "
            "assert 'baselines.registry' in sys.modules")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
