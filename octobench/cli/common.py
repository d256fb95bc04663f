"""What every command group shares: ``--set`` parsing, printing results, error messages."""

from __future__ import annotations

import dataclasses
import json

from octobench.sim import ArmConfig


def parse_overrides(cls: type, items: list[str]) -> dict[str, object]:
    """``["dt=1e-4", "drag=true"]`` -> typed keyword arguments for the frozen config ``cls``."""
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected FIELD=VALUE")
        if name not in types:
            raise SystemExit(f"--set {name}: {cls.__name__} has no such field; fields are "
                             f"{sorted(types)}")
        kind = str(types[name])
        try:
            if kind == "bool":
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                out[name] = text.lower() in ("true", "1")
            elif kind == "int":
                out[name] = int(text)
            else:
                out[name] = float(text)
        except ValueError:
            raise SystemExit(f"--set {name}={text!r}: expected a value of type {kind}") from None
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
