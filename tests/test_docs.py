"""The front page and the docs site: the site builds in strict mode, every quick ```python block of
README.md runs as written, and the README's facts match their sources (the registry, the
committed leaderboard, the package version)."""

from __future__ import annotations

import csv
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: A fence and its info string: the language, then attributes. ``not-run="reason"`` marks a block
#: this test leaves out (a deliberately long one, run elsewhere); the reason is in the README.
FENCE = re.compile(r"^```python([^\n]*)\n(.*?)^```", flags=re.S | re.M)
NOT_RUN = re.compile(r'not-run="([^"]+)"')


def _hooks():
    spec = importlib.util.spec_from_file_location("octobench_docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _env() -> dict[str, str]:
    """This tree first on the path, whatever the venv's editable install points at."""
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": str(ROOT) + (os.pathsep + path if path else "")}


def readme_blocks() -> list[tuple[str, str]]:
    return [(info.strip(), code) for info, code in FENCE.findall(README.read_text())]


def test_the_readme_is_a_front_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 300
    headings = re.findall(r"^## (.+)$", text, flags=re.M)
    order = ["Set up", "Make an env and step it", "Leaderboard", "Use octobench from your RL library",
             "Put your algorithm on the board", "How to cite", "Documentation"]
    assert [h for h in headings if h in order] == order
    # the two set-up commands come first
    first = re.search(r"```bash\n(.*?)```", text, flags=re.S).group(1).split("\n")
    assert first[0].startswith("make demo") and first[1].startswith("make test")


@pytest.mark.parametrize("where", ["README.md", *sorted(p.name for p in DOCS.glob("*.md"))])
def test_no_link_outside_the_repository_and_no_issue_numbers(where):
    text = (ROOT / where if where == "README.md" else DOCS / where).read_text()
    assert "../shared" not in text and "shared/paper" not in text
    found = re.search(r".{0,40}\bissues? \d+.{0,20}", text, flags=re.I)
    assert found is None, found.group(0)


def test_every_python_block_is_run_or_says_why_not():
    blocks = readme_blocks()
    assert blocks
    for info, _code in blocks:
        assert info == "" or NOT_RUN.search(info), f"unknown info string {info!r}"


RUN = [code for info, code in readme_blocks() if not NOT_RUN.search(info)]


@pytest.mark.parametrize("index", range(len(RUN)))
def test_the_readme_python_block_runs(index, tmp_path):
    out = subprocess.run([sys.executable, "-c", RUN[index]], capture_output=True, text=True,
                         cwd=tmp_path, env=_env(), timeout=300)
    assert out.returncode == 0, f"{RUN[index][:300]}\n---\n{out.stderr[-4000:]}"


def test_the_readme_env_table_is_the_registry():
    import octobench.envs

    rows = _hooks().readme_env_rows()
    text = README.read_text()
    assert "\n".join(rows) in text, "README env table differs from docs/hooks.py readme_env_rows()"
    current = [s for s in octobench.envs.REGISTRY.values() if not s.superseded_by]
    assert len(rows) == 2 + len(current)  # legacy ids are left out


def test_the_readme_leaderboard_is_the_committed_one():
    hooks = _hooks()
    text = README.read_text()
    section = text[text.index("## Leaderboard"):text.index("## Use octobench")]
    assert "leaderboards/octobench__forage-4arm-v1.md" in section
    with (ROOT / "leaderboards" / "octobench__forage-4arm-v1.csv").open(newline="") as handle:
        board = {row["policy"]: row for row in csv.DictReader(handle)}
    shown = re.findall(r"^\| ([a-z0-9-]+) \| (.+) \|$", section, flags=re.M)
    assert {policy for policy, _ in shown} - {"policy"} == set(board)
    n = hooks._number
    for policy, cells in shown:
        if policy == "policy":
            continue
        row = board[policy]
        food, iqm, energy, steps, muscle = (c.strip() for c in cells.split("|"))
        assert food == f"{n(row['food_collected_pct_median'])} [{n(row['food_collected_pct_q25'])}, " \
                       f"{n(row['food_collected_pct_q75'])}]"
        assert iqm == ("-" if not row["food_collected_pct_iqm"] else
                       f"{n(row['food_collected_pct_iqm'])} [{n(row['food_collected_pct_ci_low'])}, "
                       f"{n(row['food_collected_pct_ci_high'])}]")
        assert energy == (f"{n(row['net_energy_median'])} [{n(row['net_energy_q25'])}, "
                          f"{n(row['net_energy_q75'])}]")
        assert steps == n(row["steps_per_food_median"]) and muscle == n(row["muscle_energy_median"])


def test_the_citation_file_names_this_version():
    yaml = pytest.importorskip("yaml")
    import octobench

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["title"] == "octobench"
    assert str(cff["version"]) == octobench.__version__
    (paper,) = cff["references"]
    assert paper["title"] in README.read_text().replace("{CyberOctopus}", "CyberOctopus")


def test_the_docs_index_lists_every_page():
    index = (DOCS / "README.md").read_text()
    for page in DOCS.glob("*.md"):
        if page.name != "README.md":
            assert f"]({page.name})" in index, f"docs/README.md does not list {page.name}"
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in DOCS.glob("*.md"):
        assert f": {page.name}" in nav, f"mkdocs.yml's nav lacks {page.name}"


def test_the_site_builds_in_strict_mode(tmp_path):
    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None:
        missing = pytest.fail if os.environ.get("CI") else pytest.skip  # CI must build the site
        missing("mkdocs and mkdocs-material are not installed in this venv (the dev extra and "
                "requirements.lock carry them: make .venv/.installed)")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                          str(tmp_path / "site")], capture_output=True, text=True, cwd=ROOT,
                         env={**_env(), "NO_MKDOCS_2_WARNING": "1"}, timeout=600)
    assert out.returncode == 0, out.stderr[-6000:]
    site = tmp_path / "site"
    import octobench.envs

    for env_id in octobench.envs.REGISTRY:
        page = site / "envs" / env_id.rpartition("/")[2] / "index.html"
        assert page.exists(), page
        html = page.read_text()
        assert "Version History" in html and not re.search(r"\bissues? \d+", html, flags=re.I)
        assert octobench.envs.spec(env_id).history.split(" (")[0] in html
    for board in (ROOT / "leaderboards").glob("*.csv"):
        assert (site / "leaderboards" / board.stem.partition("__")[2] / "index.html").exists()
