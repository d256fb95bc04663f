"""octobench.testing, the checks an outside author runs on a policy or an env: they pass on the
baselines and on the example of docs/submit.md (its test module, run as written), and each names
what is wrong with a policy that breaks the protocol, repeats nothing or depends on its batch."""

from __future__ import annotations

import math
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from octobench.testing import (
    CheckError,
    assert_same_records,
    check_batch_independence,
    check_env_seed,
    check_policy,
    check_seed,
    first_difference,
)

ONE, TWO = "octobench/forage-1arm-v0", "octobench/forage-2arm-v0"
SUBMIT = Path(__file__).resolve().parents[1] / "docs" / "submit.md"


class SharedGenerator:
    """Crawls at random from one generator seeded when built: its draws for an episode depend
    on the other episodes of its batch."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)

    def act(self, observations: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, 2, observations.shape[:2])


def _record(**values):
    return {"env_id": ONE, "policy": "p", "train_seed": -1, "episode_seed": 0, "steps": 3,
            "steps_per_food": math.nan, "wall_time_s": 0.1, **values}


def test_records_are_compared_bit_for_bit_wall_time_aside():
    assert first_difference([_record()], [_record(wall_time_s=9.0)]) is None   # NaN equals NaN
    assert first_difference([_record()], [_record(steps=3.0)]) is None
    assert first_difference([_record()], [_record(steps=4)]) == \
        "episode seed 0 of p on octobench/forage-1arm-v0: steps 3 != 4"
    assert first_difference([_record()], []) == "1 records against 0"
    with pytest.raises(CheckError, match=r"the records differ: .*steps_per_food nan != 0.5"):
        assert_same_records([_record()], [_record(steps_per_food=0.5)])


def test_a_deterministic_baseline_passes_every_check():
    check_policy("greedy", TWO)
    assert len(check_seed("greedy", TWO, episodes=3)) == 3
    assert len(check_batch_independence("greedy", TWO, episodes=3)) == 3


def test_a_policy_on_a_generator_shared_by_its_batch_is_not_batch_independent():
    check_seed(SharedGenerator, ONE)   # a fresh one each time repeats its records
    with pytest.raises(CheckError, match=r"a batch of 4 episodes and 4 batches of one differ: "
                                         r"episode seed \d of SharedGenerator"):
        check_batch_independence(SharedGenerator, ONE)


def test_the_same_stateful_object_twice_is_told_to_pass_a_factory():
    with pytest.raises(CheckError, match="pass a callable that builds a fresh policy"):
        check_seed(SharedGenerator(), ONE)


def test_what_is_not_a_policy_is_named():
    with pytest.raises(CheckError, match="is not an object with act, a callable"):
        check_seed(3, ONE)
    with pytest.raises(CheckError, match="returned actions of shape"):
        check_policy(lambda: types.SimpleNamespace(act=lambda obs: np.zeros(2, dtype=np.int64)), ONE)


def test_an_env_repeats_itself_from_a_seed():
    first = check_env_seed(ONE, seed=3, steps=20)
    assert len(first) >= 3 + 6 * 20


def _block(marker: str) -> str:
    found = [b for b in re.findall(r"```python[^\n]*\n(.*?)```", SUBMIT.read_text(), flags=re.S)
             if marker in b]
    assert len(found) == 1, f"one ```python block with {marker!r} in {SUBMIT.name}"
    return found[0]


def test_the_test_module_of_docs_submit_runs_as_written(monkeypatch):
    policies = types.ModuleType("my_policies")
    exec(compile(_block("class OneCrawlerPolicy"), "my_policies.py", "exec"), policies.__dict__)
    monkeypatch.setitem(sys.modules, "my_policies", policies)
    module: dict = {"__name__": "test_my_policy"}
    exec(compile(_block("octobench.testing"), "test_my_policy.py", "exec"), module)
    tests = [f for name, f in module.items() if name.startswith("test_")]
    assert tests
    for test in tests:
        marks = getattr(test, "pytestmark", [])
        cases = [args for mark in marks if mark.name == "parametrize" for args in mark.args[1]]
        if not cases:
            test()
        for env_id in cases:
            test(env_id)
