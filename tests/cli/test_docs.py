"""The docs and the parser agree: every ``octobench ...`` command line of README.md and docs/*.md
parses with the real parser (``parse_args``, nothing is run), and every command is on the CLI
reference page, docs/cli.md."""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from octobench import cli

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", flags=re.S | re.M)
SPAN = re.compile(r"`(octobench [^`]+)`")
#: The placeholders of the prose's command lines, as values the parser takes.
PLACEHOLDERS = {"N": "1", "S": "0", "LO": "0.025", "HI": "0.05"}


def _command_words(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """Every command as its words: subcommands, then the choices of a first positional."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for sub in subs:
        for name, child in sub.choices.items():
            yield from _command_words(child, (*path, name))
    if not subs:
        first = next((a for a in parser._actions if not a.option_strings and a.choices), None)
        yield from ([(*path, c) for c in first.choices] if first else [path])


COMMANDS = sorted(_command_words(cli.build_parser()))


def _blocks(page: Path) -> list[str]:
    """The ``octobench`` lines of a page's code blocks (continuations joined, comments cut)."""
    lines = []
    for block in FENCE.findall(page.read_text()):
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip().startswith("octobench "):
                lines.append(" ".join(shlex.split(line, comments=True)))
    return lines


def _spans(page: Path) -> list[str]:
    """The ``octobench`` code spans of a page's prose that give more than a command's name, as
    argv: ``[optional]`` parts kept, ``a|b`` as its first choice, ``...`` dropped."""
    prose = FENCE.sub("", page.read_text())
    out = []
    for span in SPAN.findall(prose):
        words = [w.split("|")[0] for w in span.replace("[", " ").replace("]", " ").split()
                 if w != "..."]
        words = [PLACEHOLDERS.get(w, w) for w in words[1:]]
        if not any(tuple(words) == command for command in COMMANDS):
            out.append(shlex.join(["octobench", *words]))
    return out


LINES = sorted({(page.relative_to(ROOT).as_posix(), line) for page in PAGES
                for line in _blocks(page) + _spans(page)})


def test_the_docs_give_command_lines():
    assert len(LINES) > 40


@pytest.mark.parametrize(("page", "line"), LINES)
def test_every_command_line_of_the_docs_parses(page, line, capsys):
    argv = shlex.split(line)[1:]
    try:
        cli.build_parser().parse_args(argv)
    except SystemExit as exc:
        if exc.code != 0:   # --help and --version exit 0
            pytest.fail(f"{page}: {line!r} does not parse: {capsys.readouterr().err.strip()}")
    assert "deprecated" not in capsys.readouterr().err, f"{page}: {line!r} uses an old spelling"


def test_every_command_is_on_the_reference_page():
    reference = " ".join((ROOT / "docs" / "cli.md").read_text().split())
    missing = [" ".join(words) for words in COMMANDS if f"octobench {' '.join(words)}" not in reference]
    assert missing == []
