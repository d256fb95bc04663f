"""The README's "Use octobench from your RL library" snippets, run as written.

Each ```python block of that section runs in a fresh interpreter (as a user pasting it would),
so a snippet that drifts from the API or from a client library's fails here.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"
SECTION = "## Use octobench from your RL library"
#: Snippet -> the client library it needs (the lock installs them all).
CLIENTS = {"supersuit": "supersuit", "torchrl": "torchrl", "ray": "ray", "batch": "torch"}


def section_snippets() -> dict[str, str]:
    text = README.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    blocks = re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)
    named = {}
    for block in blocks:
        name = next((n for n in CLIENTS if f"import {n}" in block or f"from {n}" in block), "batch")
        named[name] = block
    return named


SNIPPETS = section_snippets()


def test_the_section_has_one_snippet_per_client():
    assert sorted(SNIPPETS) == sorted(CLIENTS)


@pytest.mark.parametrize("name", sorted(SNIPPETS))
def test_the_snippet_runs_as_written(name, tmp_path):
    pytest.importorskip(CLIENTS[name])
    out = subprocess.run([sys.executable, "-c", SNIPPETS[name]], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    print(out.stdout)
    expected = {"supersuit": "episodes logged:", "torchrl": "food:", "ray": "episode return:",
                "batch": "iteration 4:"}[name]
    assert expected in out.stdout, out.stdout
