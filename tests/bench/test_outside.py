"""Outside policies on the baseline protocol (README "Put your algorithm on the board"): the policies
below, defined here and importable as ``tests.bench.test_outside:...``, go through ``octobench eval
module:factory ID``, ``octobench.evaluate``, a run directory and ``octobench leaderboard compare``.
Each test runs in its own tmp directory (results/ lands there; the committed leaderboards are
found through the package, not in the working directory)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import octobench
from octobench import cli
from octobench.bench.core.metrics import long_format
from octobench.bench.core.outside import act_form
from octobench.bench.core.results import EpisodeStore
from octobench.bench.core.runner import Unit, evaluate
from octobench.bench.report.leaderboard import committed_leaderboards, leaderboard_file, validate_leaderboard
from octobench.testing import CheckError, check_policy

ONE, TWO, E2E = "octobench/forage-1arm-v0", "octobench/forage-2arm-v0", "octobench/forage-1arm-e2e-v0"
HERE = "tests.bench.test_outside"
BOARD = leaderboard_file(committed_leaderboards(), ONE)


# ---- outside policies ----------------------------------------------------------------------------

class NearFood:
    """Batched: reach when the nearest observed item is within 0.8 L0, else crawl."""

    def act(self, observations: np.ndarray) -> np.ndarray:
        distance = observations[..., 0]
        return ((distance == 0) | (distance > 0.8)).astype(np.int64)


class NearFoodPerAgent:
    """The same rule in PettingZoo's per-agent form (detected from the annotation)."""

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, int]:
        return {agent: int(obs[0] == 0 or obs[0] > 0.8) for agent, obs in observations.items()}


class Declared:
    act_form = "dict"

    def act(self, observations):
        return {agent: 1 for agent in observations}


def make_policy(checkpoint=None):
    return NearFood() if checkpoint is None else CheckpointPolicy(checkpoint)


class CheckpointPolicy(NearFood):
    def __init__(self, checkpoint: Path) -> None:
        self.threshold = float(Path(checkpoint).read_text())

    def act(self, observations: np.ndarray) -> np.ndarray:
        distance = observations[..., 0]
        return ((distance == 0) | (distance > self.threshold)).astype(np.int64)


class HierarchicalOnly(NearFood):
    @staticmethod
    def supports(info) -> bool:
        return info.control == "hierarchical"


# bad ones
NOT_CALLABLE = 3


def no_act():
    return object()


def wrong_shape():
    return _Returns(lambda obs: np.zeros(obs.shape[0], dtype=np.int64))


def wrong_values():
    return _Returns(lambda obs: np.full(obs.shape[:2], 2, dtype=np.int64))


def wrong_agents():
    return _PerAgent(lambda obs: {"arm_9": 0})


def unannotated_dict_policy():
    class Unannotated:
        def act(self, observations):
            return {agent: 0 for agent in observations.keys()}
    return Unannotated()


class _Returns:
    def __init__(self, fn):
        self.fn = fn

    def act(self, observations: np.ndarray) -> np.ndarray:
        return self.fn(observations)


class _PerAgent(_Returns):
    act_form = "dict"


pytestmark = pytest.mark.usefixtures("in_tmp")   # each test in its own directory (tests/conftest.py)


def _without_wall(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["metric"] != "wall_time_s"].reset_index(drop=True)


# ---- the forms -----------------------------------------------------------------------------------

def test_the_form_is_read_from_act_form_then_the_annotation():
    assert act_form(NearFood()) == "batched"
    assert act_form(NearFoodPerAgent()) == "dict"
    assert act_form(Declared()) == "dict"
    assert act_form(unannotated_dict_policy()) == "batched"
    with pytest.raises(ValueError, match="act_form"):
        act_form(type("Bad", (), {"act_form": "list", "act": lambda self, o: o})())


def test_both_forms_give_the_same_records():
    batched = octobench.evaluate(NearFood(), TWO, episodes=6, name="near-food")
    per_agent = octobench.evaluate(NearFoodPerAgent(), TWO, episodes=6, name="near-food")
    pd.testing.assert_frame_equal(_without_wall(batched), _without_wall(per_agent))


def test_evaluate_returns_the_benchmark_records():
    df = octobench.evaluate(NearFood(), ONE, episodes=5)
    assert list(df.columns) == ["env_id", "policy", "train_seed", "episode_seed", "metric", "value"]
    assert set(df["policy"]) == {"NearFood"} and set(df["train_seed"]) == {-1}
    assert sorted(set(df["episode_seed"])) == [0, 1, 2, 3, 4]
    # the same numbers as the runner's evaluation of the same policy on seeds 0-4
    from octobench.bench.core.outside import OutsidePolicy
    from octobench.envs import EnvInfo

    records = evaluate(Unit(ONE, "NearFood", -1, None), list(range(5)),
                       policy=OutsidePolicy(NearFood(), EnvInfo.of(ONE), "NearFood"))
    pd.testing.assert_frame_equal(_without_wall(df), _without_wall(long_format(records)))


def test_evaluate_takes_registered_names_and_import_paths():
    greedy = octobench.evaluate("greedy", ONE, episodes=3)
    assert set(greedy["policy"]) == {"greedy"}
    by_path = octobench.evaluate(f"{HERE}:make_policy", ONE, episodes=3)
    by_object = octobench.evaluate(NearFood(), ONE, episodes=3, name=f"{HERE}:make_policy")
    pd.testing.assert_frame_equal(_without_wall(by_path), _without_wall(by_object))


def test_import_of_octobench_stays_free_of_torch():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import sys, octobench; octobench.evaluate; "
                          "assert 'torch' not in sys.modules and 'numba' not in sys.modules"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


# ---- the CLI, a run directory and the leaderboard comparison --------------------------------------

def test_eval_of_an_outside_policy_prints_its_table(capsys):
    cli.main(["eval", "--policy", f"{HERE}:make_policy", "--env", ONE, "--episodes", "3"])
    out = capsys.readouterr().out
    assert f"## {ONE}" in out and f"| {HERE}:make_policy" in out


def test_eval_into_a_run_and_compare_with_the_leaderboard(tmp_path, capsys):
    cli.main(["eval", "--policy", f"{HERE}:make_policy", "--env", ONE, "--episodes", "4", "--run-id", "mine"])
    capsys.readouterr()
    stored = EpisodeStore(tmp_path / "results" / "mine").frame()
    assert set(stored["policy"]) == {f"{HERE}:make_policy"}
    direct = octobench.evaluate(f"{HERE}:make_policy", ONE, episodes=4)
    pd.testing.assert_frame_equal(_without_wall(stored), _without_wall(direct))

    cli.main(["leaderboard", "compare", "mine"])
    out = capsys.readouterr().out
    table = [" ".join(line.split()) for line in out.splitlines() if line.startswith("| ")]
    board = validate_leaderboard(BOARD)
    assert len(table) == 1 + len(board) + 1          # header, committed rows, ours
    ours = next(line for line in table if HERE in line)
    assert "| run mine | 4 |" in ours
    for policy in board["policy"]:
        assert any(f"| {policy} | leaderboard |" in line for line in table), policy
    assert "compare like with like (--episodes 100)" in out
    assert "ranked by net_energy_median (higher is better)" in out
    assert max(len(line) for line in out.splitlines() if line.startswith("| ")) <= 120
    cli.main(["leaderboard", "compare", "mine", "--wide"])
    wide = capsys.readouterr().out
    assert "net_energy IQM [95% CI]" in wide and "net_energy IQM [95% CI]" not in out
    # the committed leaderboard is untouched
    assert validate_leaderboard(BOARD).equals(board)
    assert not (tmp_path / "leaderboards").exists()


def test_bench_runs_outside_policies_beside_baselines(tmp_path, capsys):
    cli.main(["bench", "--envs", ONE, E2E, "--policies", "greedy", f"{HERE}:HierarchicalOnly",
              "--episodes", "2", "--run-id", "both"])
    records = EpisodeStore(tmp_path / "results" / "both").records()
    assert {(r["env_id"], r["policy"]) for r in records} == {
        (ONE, "greedy"), (ONE, f"{HERE}:HierarchicalOnly")}   # its supports() skips e2e
    capsys.readouterr()
    cli.main(["leaderboard", "compare", "both"])
    out = " ".join(capsys.readouterr().out.split())
    assert f"{HERE}:HierarchicalOnly | run both |" in out and "| greedy | leaderboard |" in out


def test_a_checkpoint_goes_to_the_factory(tmp_path, capsys):
    (tmp_path / "threshold.txt").write_text("0.3")
    cli.main(["eval", "--policy", f"{HERE}:make_policy", "--env", ONE, "--episodes", "2", "--checkpoint",
              str(tmp_path / "threshold.txt"), "--run-id", "ckpt"])
    records = EpisodeStore(tmp_path / "results" / "ckpt").records()
    assert {r["train_seed"] for r in records} == {0}


def test_compare_of_a_run_without_outside_policies_says_so(capsys):
    cli.main(["bench", "--envs", ONE, "--policies", "greedy", "--episodes", "1", "--run-id", "base"])
    capsys.readouterr()
    cli.main(["leaderboard", "compare", "base"])
    assert "holds no outside policy" in capsys.readouterr().out


def test_a_module_in_the_working_directory_is_found(tmp_path, capsys):
    (tmp_path / "my_policy_module.py").write_text(
        "import numpy as np\n\nclass P:\n    def act(self, obs):\n"
        "        return np.ones(obs.shape[:2], dtype=np.int64)\n")
    cli.main(["eval", "--policy", "my_policy_module:P", "--env", ONE, "--episodes", "2"])
    assert "| my_policy_module:P" in capsys.readouterr().out


# ---- bad input ---------------------------------------------------------------------------------

@pytest.mark.parametrize(("policy", "match"), [
    ("no_colon.module.factory", "module:factory"),
    ("no_such_module_xyz:make", "no module named 'no_such_module_xyz'"),
    (f"{HERE}:missing", "has no attribute 'missing'"),
    (f"{HERE}:NOT_CALLABLE", "is a int, not a callable"),
    (f"{HERE}:no_act", "has no act method"),
    (f"{HERE}:wrong_shape", r"returned actions of shape \(3,\).*expected \(3, 1\)"),
    (f"{HERE}:wrong_values", r"on octobench/forage-1arm-v0: action .*2.* of arm_0 \(episode 0\) is "
                             r"not in Discrete\(2\): expected 0 \(reach all\) or 1 \(crawl\)"),
    (f"{HERE}:wrong_agents", r"returned \{'arm_9': 0\}; expected a dict with one action for each agent"),
    (f"{HERE}:unannotated_dict_policy", "act_form = 'dict'"),
    (":make", "not an import path"),
])
def test_bad_outside_policies_exit_naming_what_was_given_and_what_is_allowed(policy, match):
    with pytest.raises(SystemExit) as err:
        cli.main(["eval", "--policy", policy, "--env", ONE, "--episodes", "3"])
    message = str(err.value.code)
    assert policy.partition(":")[0] in message or "policy" in message
    import re
    assert re.search(match, message), message


@pytest.mark.parametrize("policy", [NearFood(), NearFoodPerAgent(), Declared(), make_policy,
                                    f"{HERE}:make_policy", "greedy"])
def test_the_good_policies_pass_the_protocol_check(policy):
    check_policy(policy, ONE)
    check_policy(policy, TWO, batch_sizes=(2,))


@pytest.mark.parametrize(("factory", "match"), [
    (no_act, "has no act method"),
    (wrong_shape, r"returned actions of shape \(1,\).*expected \(1, 1\)"),
    (wrong_values, r"a batch of 1, step 0: action .*2.* of arm_0 \(episode 0\) is not in Discrete\(2\)"),
    (wrong_agents, r"returned \{'arm_9': 0\}; expected a dict with one action for each agent"),
    (unannotated_dict_policy, "act_form = 'dict'"),
    (lambda: _Returns(lambda obs: np.zeros(obs.shape[:2])), "dtype float64; expected integers"),
])
def test_the_protocol_check_names_what_a_bad_policy_gets_wrong(factory, match):
    with pytest.raises(CheckError, match=match):
        check_policy(factory, ONE)


def test_the_protocol_check_runs_only_where_supports_says():
    check_policy(HierarchicalOnly(), ONE)
    with pytest.raises(CheckError, match="supports"):
        check_policy(HierarchicalOnly(), E2E)


def test_eval_resume_needs_a_run_id():
    with pytest.raises(SystemExit, match="--run-id"):
        cli.main(["eval", "--policy", f"{HERE}:make_policy", "--env", ONE, "--episodes", "1", "--resume"])


def test_a_factory_that_takes_no_checkpoint_is_told_so(tmp_path):
    (tmp_path / "c.pt").write_bytes(b"")
    with pytest.raises(SystemExit, match="called with the checkpoint path"):
        cli.main(["eval", "--policy", f"{HERE}:NearFood", "--env", ONE, "--episodes", "1", "--checkpoint",
                  str(tmp_path / "c.pt")])


def test_evaluate_rejects_bad_objects_and_arguments():
    with pytest.raises(ValueError, match="has no act method"):
        octobench.evaluate(object(), ONE, episodes=1)
    with pytest.raises(ValueError, match="episodes"):
        octobench.evaluate(NearFood(), ONE, episodes=0)
    with pytest.raises(KeyError, match="not registered"):
        octobench.evaluate(NearFood(), "octobench/forage-9arm-v0", episodes=1)
    with pytest.raises(ValueError, match="does not support"):
        octobench.evaluate(HierarchicalOnly(), E2E, episodes=1)


def test_wrong_e2e_actions_name_the_box():
    def bad(observations):
        return np.full((*observations.shape[:2], 34), 9.0)

    with pytest.raises(ValueError, match=r"not in Box\(34,\)"):
        octobench.evaluate(_Returns(bad), E2E, episodes=1)
    assert not math.isnan(octobench.evaluate(
        _Returns(lambda o: np.zeros((*o.shape[:2], 34))), E2E, episodes=1)["value"].iloc[0])
