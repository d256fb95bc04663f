"""House rules checked by the suite: ruff lint and the import-linter layer contracts (GUIDE)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(tool: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / tool), *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff_is_clean():
    result = _run("ruff", "check", "octobench", "baselines", "tests")
    assert result.returncode == 0, result.stdout + result.stderr


def test_import_layers_hold():
    result = _run("lint-imports")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "broken" in result.stdout and " 0 broken" in result.stdout
    # the baselines are held to octobench's public API, and octobench never imports them
    text = " ".join(result.stdout.split())
    assert "baselines import octobench's public API only KEPT" in text
    assert "octobench never imports baselines" in text
