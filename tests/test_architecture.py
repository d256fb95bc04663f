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


def test_no_import_cycle_in_the_packages():
    """No module imports, directly or through others, a module that imports it back (lazy
    function-level imports included, and imports under ``if TYPE_CHECKING:`` too: a circle of
    annotations is a circle of concepts): the layer contracts alone allow cycles inside a layer."""
    import grimp

    graph = grimp.build_graph("octobench", "baselines", exclude_type_checking_imports=False)
    cycles = sorted((module, imported) for module in graph.modules
                    for imported in graph.find_modules_directly_imported_by(module)
                    if imported in graph.modules and module in graph.find_upstream_modules(imported))
    assert cycles == []
