"""Recorded command lines compared by what they say, not how: parsed by the real parsers, where
the old spellings of docs/cli.md mean what the new ones do."""

from __future__ import annotations

import shlex

BENCHMARL = ["python", "-m", "octobench.integrations.benchmarl"]


def parsed(command: str) -> dict:
    """The arguments of an ``octobench ...`` or BenchMARL-module command line."""
    words = shlex.split(command)
    if words[0] == "octobench":
        from octobench.cli import build_parser

        return vars(build_parser().parse_args(words[1:]))
    if words[:3] == BENCHMARL:
        from octobench.integrations.benchmarl import build_parser

        return vars(build_parser().parse_args(words[3:]))
    raise ValueError(f"not an octobench command line: {command!r}")
