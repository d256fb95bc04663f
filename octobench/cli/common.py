"""What every command group shares: the flag grammar, ``--set`` values, printing results, errors.

The grammar (docs/cli.md), one flag per meaning, the same name, help and meaning in every command
(each added by one helper below):

    --env ID                  one env id                    --envs ID [ID ...]          several
    --policy NAME             one policy                    --policies NAME [NAME ...]  several
    --train-seed S            the training seed of a checkpoint  (--train-seeds S [S ...]: several)
    --episode-seed S          the reset seed of an episode
    --build-seed S            the seed of a rebuilt artifact (workspace, basis, NN-ES)
    --sample-seed S           the seed of a study's random draws (profiles, targets, obstacles)
    --set FIELD=VALUE         a setting (octobench.assignments reads VALUE)

No command takes an env id or a policy as a positional argument. The old spellings (positional
``POLICY ID`` of eval and train, ``ID`` of render, ``--seed``, ``--seeds``, oracle's ``--env``
for several ids) still parse, hidden from the help, and print a one-line deprecation warning.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from octobench.assignments import parse_value
from octobench.sim import ArmConfig

METAVARS = {"env": "ID", "policy": "NAME"}
SEEDS = {
    "train": "the training seed of the checkpoint",
    "episode": "the reset seed of the episode (its food layout)",
    "build": "the seed of the build",
    "sample": "the seed of the random draws",
}


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose options may stand in for a deprecated positional: their presence
    is checked after parsing (:func:`add_env`, :func:`add_policy`)."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        missing = [flag for dest, flag in getattr(self, "required_after", ())
                   if getattr(namespace, dest, None) is None]
        if missing:
            self.error(f"the following arguments are required: {', '.join(missing)}")
        return namespace, extras


class Deprecated(argparse.Action):
    """A hidden old spelling: stores into the new flag's ``dest`` after a one-line warning."""

    def __init__(self, option_strings, dest, new: str, **kwargs) -> None:
        self.new = new
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if values is None:   # an absent optional positional
            return
        old = option_string or f"the {self.dest} as a positional argument"
        print(f"octobench: {old} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def _default(default: object) -> str:
    """The help's closing words: the default, or that the flag is required."""
    return " (required)" if default is None else f" (default: {default})"


def _positional_alias(sub: argparse.ArgumentParser, dest: str, flag: str, required: bool) -> None:
    """A hidden positional that stores into ``flag``'s ``dest``; ``flag`` is then checked after
    parsing (:class:`Parser`), not by argparse, which would refuse the positional form."""
    sub.add_argument(dest, nargs="?", action=Deprecated, new=f"{flag} {METAVARS[dest]}")
    if required:
        sub.required_after = [*getattr(sub, "required_after", ()), (dest, flag)]


def add_env(sub: argparse.ArgumentParser, default: str | None = None, note: str = "",
            positional_alias: bool = False) -> None:
    """``--env ID``: the one env id a command runs on (required without a default)."""
    required = default is None
    sub.add_argument("--env", dest="env", metavar="ID", default=default,
                     required=required and not positional_alias,
                     help=f"a registered env id (octobench envs lists them){note}{_default(default)}")
    if positional_alias:
        _positional_alias(sub, "env", "--env", required)


def add_envs(sub: argparse.ArgumentParser, default: str | None = None, required: bool = False,
             deprecated: tuple[str, ...] = ()) -> None:
    """``--envs ID [ID ...]``: the env ids a command runs on (``deprecated``: old spellings)."""
    sub.add_argument("--envs", dest="envs", nargs="+", metavar="ID", required=required and not deprecated,
                     help=f"registered env ids (octobench envs lists them)"
                     f"{_default(default) if default or required else ''}")
    for old in deprecated:
        sub.add_argument(old, dest="envs", nargs="+", action=Deprecated, new="--envs ID [ID ...]")
    if required and deprecated:
        sub.required_after = [*getattr(sub, "required_after", ()), ("envs", "--envs")]


def add_policy(sub: argparse.ArgumentParser, default: str | None = None, note: str = "",
               positional_alias: bool = False) -> None:
    """``--policy NAME``: one policy, a registered baseline or an outside ``module:factory``."""
    required = default is None
    sub.add_argument("--policy", dest="policy", metavar="NAME", default=default,
                     required=required and not positional_alias,
                     help=f"a registered baseline, or an outside policy's import path "
                     f"module:factory{note}{_default(default)}")
    if positional_alias:
        _positional_alias(sub, "policy", "--policy", required)


def add_policies(sub: argparse.ArgumentParser, default: str | list[str] | None = None,
                 required: bool = False, note: str = "") -> None:
    """``--policies NAME [NAME ...]``: registered baselines and outside ``module:factory`` paths
    (``default``: the names, or the words that say what is taken without the flag)."""
    shown = " ".join(default) if isinstance(default, list) else default
    sub.add_argument("--policies", dest="policies", nargs="+", metavar="NAME", required=required,
                     default=default if isinstance(default, list) else None,
                     help=f"registered baselines and outside policies' import paths "
                     f"module:factory{note}{_default(shown) if shown or required else ''}")


def add_seed(sub: argparse.ArgumentParser, kind: str, default: int = 0, note: str = "",
             old_seed: bool = True) -> None:
    """``--train-seed``, ``--episode-seed``, ``--build-seed`` or ``--sample-seed`` (``kind``: a
    key of :data:`SEEDS`); ``old_seed``: the command's old ``--seed`` meant this one, a
    deprecated alias."""
    dest, flag = f"{kind}_seed", f"--{kind}-seed"
    sub.add_argument(flag, dest=dest, type=int, default=default, metavar="S",
                     help=f"{SEEDS[kind]}{note}{_default(default)}")
    if old_seed:
        sub.add_argument("--seed", dest=dest, type=int, action=Deprecated, new=f"{flag} S")


def add_train_seeds(sub: argparse.ArgumentParser, default: str, parse: type = int) -> None:
    """``--train-seeds S [S ...]``: training seeds (``--seeds``: a deprecated alias)."""
    sub.add_argument("--train-seeds", dest="train_seeds", nargs="+", type=parse, metavar="S",
                     default=None, help=f"training seeds of the checkpoints (default: {default})")
    sub.add_argument("--seeds", dest="train_seeds", nargs="+", type=parse, action=Deprecated,
                     new="--train-seeds S [S ...]")


def add_set(sub: argparse.ArgumentParser, what: str, metavar: str = "FIELD=VALUE") -> None:
    """``--set FIELD=VALUE`` (repeatable); VALUE is JSON, else a Python literal, else a string."""
    sub.add_argument("--set", action="append", default=[], metavar=metavar,
                     help=f"{what} (repeatable); VALUE is JSON (19, 1e-4, true, [64,64]), else a "
                     "Python literal ((0.0245, 0.049): a tuple), else a string")


def parse_overrides(cls: type, items: list[str]) -> dict[str, object]:
    """``["dt=1e-4", "drag=true"]`` -> typed keyword arguments for the frozen config ``cls``: each
    value read by :func:`octobench.assignments.parse_value`, then checked against the field's
    type (an int is taken for a float; 0 and 1 for a bool)."""
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected FIELD=VALUE")
        if name not in types:
            raise SystemExit(f"--set {name}: {cls.__name__} has no such field; fields are "
                             f"{sorted(types)}")
        value, kind = parse_value(text), types[name]
        if kind == "bool" and value in (0, 1) and not isinstance(value, float):
            out[name] = bool(value)
        elif kind == "int" and isinstance(value, int) and not isinstance(value, bool):
            out[name] = value
        elif kind == "float" and isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value)
        else:
            raise SystemExit(f"--set {name}={text!r}: expected a value of type {kind}")
    return out


def arm_config(items: list[str]) -> ArmConfig:
    """The ArmConfig of ``--set FIELD=VALUE`` items (SystemExit naming a bad one)."""
    try:
        return ArmConfig(**parse_overrides(ArmConfig, items))
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


def print_result(result: dict, as_json: bool) -> None:
    """A command's result dict as JSON or as aligned ``key value`` lines."""
    if as_json:
        print(json.dumps(result, indent=2))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key}:")
            for k, v in value.items():
                print(f"  {k:<40} {fmt(v)}")
        else:
            print(f"{key:<42} {fmt(value)}")


def fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}={fmt(v)}" for k, v in value.items())
    return str(value)


def message(exc: Exception) -> str:
    """The text of an error for the user (KeyError's str() adds quotes; OSError's args[0] is
    the errno)."""
    return str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
