"""The docs, the help and the parser agree: every ``octobench ...`` command line of README.md,
docs/*.md and the top-level help (``octobench --help``) parses with the real parser
(``parse_args``, nothing is run), and every command is on the CLI reference page, docs/cli.md."""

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


def _argv(synopsis: str) -> list[str] | None:
    """A synopsis (``octobench render --env ID [--policy NAME]``) as argv: ``[optional]`` parts
    kept, ``a|b`` as its first choice, placeholders as values (``...`` after a number dropped,
    else a value); None for a command's bare name."""
    words: list[str] = []
    for word in synopsis.replace("[", " ").replace("]", " ").split()[1:]:
        if not (word == "..." and words and words[-1] in PLACEHOLDERS.values()):  # "S ...": S
            words.append(PLACEHOLDERS.get(word, word.split("|")[0]))
    return None if tuple(words) in COMMANDS else words


def _spans(page: Path) -> list[str]:
    """The ``octobench`` code spans of a page's prose that give more than a command's name."""
    argvs = (_argv(span) for span in SPAN.findall(FENCE.sub("", page.read_text())))
    return [shlex.join(["octobench", *argv]) for argv in argvs if argv is not None]


def _help_lines() -> list[str]:
    """The synopses of the top-level help (its first column; indented ``[...]`` and ``--...``
    lines continue the one above)."""
    synopses: list[str] = []
    for line in cli.__doc__.splitlines():
        first = line.strip().split("  ")[0]
        if line.startswith("    octobench "):
            synopses.append(first)
        elif synopses and line.startswith("     ") and first.startswith(("[", "--")):
            synopses[-1] += " " + first
    return [shlex.join(["octobench", *argv]) for argv in map(_argv, synopses) if argv is not None]


LINES = sorted({(page.relative_to(ROOT).as_posix(), line) for page in PAGES
                for line in _blocks(page) + _spans(page)}
               | {("octobench --help", line) for line in _help_lines()})


def test_the_docs_and_the_help_give_command_lines():
    assert len(LINES) > 40 and sum(page == "octobench --help" for page, _ in LINES) >= 15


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
