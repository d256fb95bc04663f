"""One flag grammar over every command (docs/cli.md, octobench/cli/common.py) and one reading of
``--set`` values (octobench/assignments.py)."""

from __future__ import annotations

import argparse

import pytest

from octobench import cli
from octobench.assignments import parse_assignments, parse_value, split_values
from octobench.cli.common import SEEDS

#: The one help sentence each shared flag starts with, whatever the command.
SHARED = {"--env": "a registered env id (octobench envs lists them)",
          "--envs": "registered env ids (octobench envs lists them)",
          "--policy": "a registered baseline, or an outside policy's import path module:factory",
          "--policies": "registered baselines and outside policies' import paths module:factory",
          "--train-seeds": "training seeds of the checkpoints",
          **{f"--{kind}-seed": text for kind, text in SEEDS.items()}}
SEED_FLAGS = {f"--{kind}-seed" for kind in SEEDS} | {"--train-seeds"}


def commands(parser: argparse.ArgumentParser = None, path: tuple[str, ...] = ()):
    """(words, parser) of every command, nested ones included."""
    parser = parser or cli.build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, parser
    for sub in subs:
        for name, child in sub.choices.items():
            yield from commands(child, (*path, name))


def _shown(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if a.help != argparse.SUPPRESS]


def test_every_shared_flag_has_one_help_sentence_everywhere():
    wrong = [(" ".join(path), flag, action.help) for path, parser in commands()
             for action in _shown(parser) for flag in action.option_strings
             if flag in SHARED and not action.help.startswith(SHARED[flag])]
    assert wrong == []


def test_no_command_shows_a_positional_id_or_policy_or_a_bare_seed():
    shown = [(" ".join(path), action.dest) for path, parser in commands() for action in _shown(parser)
             if (not action.option_strings and action.dest in ("env", "env_id", "policy"))
             or any(flag in ("--seed", "--seeds") for flag in action.option_strings)]
    assert shown == []
    seeds = {flag for _, parser in commands() for action in _shown(parser)
             for flag in action.option_strings if "seed" in flag}
    assert seeds == SEED_FLAGS


@pytest.mark.parametrize(("old", "new", "warning"), [
    (["eval", "random", "octobench/forage-1arm-v0", "--seed", "3"],
     ["eval", "--policy", "random", "--env", "octobench/forage-1arm-v0", "--train-seed", "3"],
     "use --policy NAME"),
    (["train", "ppo-central", "octobench/forage-2arm-v0", "--seed", "1", "--iterations", "2"],
     ["train", "--policy", "ppo-central", "--env", "octobench/forage-2arm-v0", "--train-seed", "1",
      "--iterations", "2"], "use --train-seed S"),
    (["render", "octobench/forage-2arm-v0", "--seed", "4"],
     ["render", "--env", "octobench/forage-2arm-v0", "--episode-seed", "4"], "use --env ID"),
    (["oracle", "build", "--env", "a", "b"], ["oracle", "build", "--envs", "a", "b"], "use --envs"),
    (["bench", "--seeds", "0", "1"], ["bench", "--train-seeds", "0", "1"], "use --train-seeds"),
    (["sweep", "--policies", "p", "--envs", "e", "--seeds", "0-4"],
     ["sweep", "--policies", "p", "--envs", "e", "--train-seeds", "0-4"], "use --train-seeds"),
    (["control", "basis", "--seed", "2"], ["control", "basis", "--build-seed", "2"], "use --build-seed"),
    (["control", "eval", "--seed", "2"], ["control", "eval", "--sample-seed", "2"], "use --sample-seed"),
    (["validate", "sim", "--seed", "2"], ["validate", "sim", "--sample-seed", "2"], "use --sample-seed"),
    (["reflex", "replay", "--seed", "2"], ["reflex", "replay", "--sample-seed", "2"], "use --sample-seed"),
])
def test_old_spellings_parse_as_the_new_ones_with_a_one_line_warning(old, new, warning, capsys):
    parser = cli.build_parser()
    assert vars(parser.parse_args(new)) == vars(parser.parse_args(old))
    err = capsys.readouterr().err
    assert warning in err and all(line.startswith("octobench: ") for line in err.splitlines())


@pytest.mark.parametrize("argv", [["eval", "--policy", "random"], ["eval", "random"],
                                  ["train", "--env", "octobench/forage-2arm-v0"], ["render"],
                                  ["oracle", "show"]])
def test_a_missing_env_or_policy_is_a_usage_error(argv, capsys):
    with pytest.raises(SystemExit) as done:
        cli.build_parser().parse_args(argv)
    assert done.value.code == 2 and "the following arguments are required" in capsys.readouterr().err


@pytest.mark.parametrize(("text", "value"), [
    ("19", 19), ("1e-4", 1e-4), ("true", True), ("True", True), ("null", None), ("[64,64]", [64, 64]),
    ("(0.0245, 0.049)", (0.0245, 0.049)), ("'x'", "x"), ('"x"', "x"), ("tanh", "tanh"),
    ("nnes.net", "nnes.net"), ("", ""),
])
def test_a_value_is_json_else_a_python_literal_else_a_string(text, value):
    assert parse_value(text) == value and type(parse_value(text)) is type(value)


def test_the_list_form_splits_outside_brackets_and_reads_each_value_alike():
    assert split_values("1,[64,64],(1, 2),x") == ["1", "[64,64]", "(1, 2)", "x"]
    assert parse_assignments(["n_food=19", "nnes.net.0.weight[0,0]=1e-4",
                              "obstacle_size=(0.0245, 0.049)"]) == {
        "n_food": 19, "nnes.net.0.weight[0,0]": 1e-4, "obstacle_size": (0.0245, 0.049)}
    with pytest.raises(ValueError, match="expected FIELD=VALUE"):
        parse_assignments(["n_food"])


def test_the_commands_recorded_beside_the_shipped_checkpoints_still_parse():
    """They predate the grammar (docs/cli.md): their old spellings parse as the new ones."""
    import json
    import shlex
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints"
    commands = [json.loads(path.read_text())["command"] for path in sorted(root.glob("*/*/seed_*.json"))]
    commands = [c for c in commands if c.startswith("octobench ")]
    assert len(commands) >= 20
    parser = cli.build_parser()
    for command in commands:
        args = parser.parse_args(shlex.split(command)[1:])
        assert args.command == "train" and args.env.startswith("octobench/") and args.train_seed >= 0
