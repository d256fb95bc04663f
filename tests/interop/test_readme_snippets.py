"""The "Use octobench from your RL library" snippets, run as written.

Each ```python block of docs/libraries.md runs in a fresh interpreter (as a user pasting it
would), so a snippet that drifts from the API or from a client library's fails here. The README's
section shows the same snippets (all but the CleanRL-style loop and the batched torchrl env),
verbatim: checked below, so running the docs page's blocks runs the README's too.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PAGE = ROOT / "docs" / "libraries.md"
SECTION = "## Use octobench from your RL library"
#: Snippet -> the client library it needs (the lock installs them all); ``make_torchrl`` is the
#: batched torchrl env's (the page only).
CLIENTS = {"supersuit": "supersuit", "torchrl": "torchrl", "ray": "ray", "batch": "torch",
           "make_torchrl": "torchrl"}
#: A fence's info string may carry attributes after the language (README: not-run="...").
BLOCK = re.compile(r"```python[^\n]*\n(.*?)```", flags=re.S)


def readme_section_blocks() -> list[str]:
    text = README.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    return BLOCK.findall(text[start:end])


def page_snippets() -> dict[str, str]:
    named = {}
    for block in BLOCK.findall(PAGE.read_text()):
        name = "make_torchrl" if "octobench.make_torchrl(" in block else \
            next((n for n in CLIENTS if f"import {n}" in block or f"from {n}" in block), "batch")
        assert name not in named, f"two snippets of {name} on the page"
        named[name] = block
    return named


SNIPPETS = page_snippets()


def test_the_page_has_one_snippet_per_client():
    assert sorted(SNIPPETS) == sorted(CLIENTS)


def test_the_readme_shows_the_page_snippets_verbatim():
    blocks = readme_section_blocks()
    assert len(blocks) == 3
    for block in blocks:
        assert block in SNIPPETS.values(), block[:200]


@pytest.mark.parametrize("name", sorted(SNIPPETS))
def test_the_snippet_runs_as_written(name, tmp_path):
    pytest.importorskip(CLIENTS[name])
    out = subprocess.run([sys.executable, "-c", SNIPPETS[name]], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    print(out.stdout)
    expected = {"supersuit": "episodes logged:", "torchrl": "food:", "ray": "episode return:",
                "batch": "iteration 4:", "make_torchrl": "episodes: 128"}[name]
    assert expected in out.stdout, out.stdout
