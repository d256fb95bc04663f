"""``octobench envs`` and ``octobench render``: the ids with their spaces, and an episode of any
policy ``eval`` takes (a registered baseline, trained ones included, or ``module:factory``)."""

import json

import pytest
from PIL import Image

from octobench import cli
from octobench.envs import REGISTRY

REGISTERED = ("octobench/forage-1arm-v0", "octobench/forage-2arm-v0", "octobench/forage-4arm-v0",
              "octobench/forage-1arm-dynamic-v0", "octobench/forage-2arm-dynamic-v0",
              "octobench/forage-4arm-dynamic-v0", "octobench/forage-1arm-e2e-v0")
TWO = "octobench/forage-2arm-v0"


def test_envs_json_lists_every_registered_id(capsys):
    cli.main(["envs", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert set(result) == set(REGISTRY) and set(REGISTERED) <= set(result)
    four = result["octobench/forage-4arm-v0"]
    assert (four["agents"], four["physics"], four["control"]) == (4, "static", "hierarchical")
    assert four["action_space"] == {"type": "Discrete", "n": 2, "text": "Discrete(2)"}
    assert four["state_space"]["shape"] == [4 * four["observation_space"]["shape"][0]]
    assert result["octobench/forage-1arm-e2e-v0"]["action_space"]["shape"] == [34]
    assert {i: r["superseded_by"] for i, r in result.items() if r["superseded_by"]} == {
        i: s.superseded_by for i, s in REGISTRY.items() if s.superseded_by}


def _render(argv: list[str], capsys) -> dict:
    cli.main(["render", *argv, "--json"])
    return json.loads(capsys.readouterr().out)


def test_render_command_prints_the_summary(tmp_path, capsys):
    out = tmp_path / "one.gif"
    result = _render(["--env", TWO, "--policy", "random", "--episode-seed", "2", "--max-steps", "1",
                      "--out", str(out)], capsys)
    assert result["frames"] == 2 and result["episode_seed"] == 2 and out.exists()
    with pytest.raises(SystemExit, match="is not registered"):
        cli.main(["render", "--env", "octobench/nope-v0", "--out", str(out)])


def test_render_a_trained_baseline_from_its_shipped_checkpoint(tmp_path, capsys):
    out = tmp_path / "ppo.gif"
    result = _render(["--env", TWO, "--policy", "ppo-decentral", "--train-seed", "1",
                      "--max-steps", "3", "--out", str(out)], capsys)
    assert (result["policy"], result["train_seed"], result["steps"]) == ("ppo-decentral", 1, 3)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 4
    with pytest.raises(SystemExit, match="no shipped checkpoint"):
        cli.main(["render", "--env", TWO, "--policy", "ppo-decentral", "--train-seed", "99",
                  "--out", str(out)])


def test_render_an_outside_policy(tmp_path, capsys):
    out = tmp_path / "reach.gif"
    result = _render(["--env", TWO, "--policy", "tests.bench.fault_policies:Reach",
                      "--max-steps", "2", "--out", str(out)], capsys)
    assert (result["train_seed"], result["frames"]) == (-1, 3) and out.is_file()


def test_the_old_positional_id_and_seed_still_render_with_a_warning(tmp_path, capsys):
    out = tmp_path / "old.gif"
    cli.main(["render", TWO, "--seed", "2", "--max-steps", "1", "--out", str(out), "--json"])
    printed = capsys.readouterr()
    assert json.loads(printed.out)["episode_seed"] == 2 and out.exists()
    assert "use --env ID" in printed.err and "use --episode-seed S" in printed.err
