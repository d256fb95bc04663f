"""A wheel install finds what the project ships (docs/protocol.md 8.2): a wheel built from this
tree, installed into a fresh venv without downloading anything (the dependencies are this venv's,
through a ``.pth`` line), run from a temporary directory. ``leaderboard compare`` and ``check
--only`` print what they print from the checkout, and ``check --update`` there asks for
``--reference``.

Marked slow (about 1 minute on 2 cores: the wheel's numba kernels compile into their own cache);
``make check`` runs it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from octobench.bench.report.leaderboard import committed_run

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
UNITS = ["octobench/forage-1arm-v1|greedy|-1", "octobench/forage-2arm-v1|q-policy|-1"]
POLICY = """import numpy as np


class NearFood:
    def act(self, observations):
        distance = observations[..., 0]
        return ((distance == 0) | (distance > 0.8)).astype(np.int64)


def make_policy():
    return NearFood()
"""
#: Not copied into the tree the wheel is built from: environments, caches, git, earlier builds.
SKIP = {".git", ".venv", ".venv-lock", "build", "__pycache__", ".pytest_cache", ".ruff_cache",
        ".hypothesis", "octobench.egg-info"}


def _run(command: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """(the wheel venv's bin directory, its environment, a working directory)."""
    root = tmp_path_factory.mktemp("wheel")
    source = root / "source"
    shutil.copytree(ROOT, source, symlinks=True, ignore=lambda d, names: [n for n in names if n in SKIP])
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                  "--no-index", "-w", str(root / "dist"), str(source)], root, dict(os.environ))
    assert built.returncode == 0, built.stdout + built.stderr
    wheel = next((root / "dist").glob("octobench-*.whl"))
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    installed = _run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"),
                      "install", "--no-deps", "--no-index", str(wheel)], root, dict(os.environ))
    assert installed.returncode == 0, installed.stdout + installed.stderr
    # the dependencies: this venv's site-packages, appended after the wheel's (written after the
    # install, so pip never sees the editable octobench there; a plain path line does not run
    # that directory's .pth files, so the checkout's editable finder stays out)
    site = Path(_run([str(venv / "bin" / "python"), "-c", "import sysconfig; "
                      "print(sysconfig.get_paths()['purelib'])"], root, {}).stdout.strip())
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["NUMBA_CACHE_DIR"] = str(root / "numba")
    work = root / "work"
    work.mkdir()
    where = _run([str(venv / "bin" / "python"), "-c", "import octobench, baselines; "
                  "print(octobench.__file__); print(baselines.__file__)"], work, env)
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout
    return venv / "bin", env, work


def test_the_wheel_holds_the_committed_files_as_files(wheel_env):
    """The links of octobench/data are copied as real files, and the wheel's copies are read."""
    bin_dir, env, work = wheel_env
    done = _run([str(bin_dir / "python"), "-c",
                 "from octobench.bench.report.leaderboard import committed_leaderboards as c; "
                 "from octobench.bench.core.results import committed_results as r; "
                 "from octobench.provenance import checkout_root; "
                 "print(c()); print(r()); print(checkout_root())"], work, env)
    boards, results, checkout = done.stdout.split()
    assert checkout == "None" and Path(boards).is_relative_to(bin_dir.parent.resolve())
    assert not (Path(boards) / "reference.json").is_symlink() and Path(results).is_dir()
    assert sorted(p.name for p in Path(boards).glob("*.csv")) == sorted(
        p.name for p in (ROOT / "leaderboards").glob("*.csv"))
    assert (Path(boards) / "reference.json").read_bytes() == (
        ROOT / "leaderboards" / "reference.json").read_bytes()
    run = committed_run("octobench/forage-1arm-v1").name  # the run behind the committed board
    assert (Path(results) / run / "manifest.json").is_file()


def test_compare_and_check_print_the_same_from_a_wheel_as_from_the_checkout(wheel_env):
    bin_dir, env, work = wheel_env
    (work / "my_policy.py").write_text(POLICY)
    made = _run([str(bin_dir / "octobench"), "eval", "--policy", "my_policy:make_policy",
                 "--env", "octobench/forage-1arm-v1", "--episodes", "3", "--run-id", "mine"], work, env)
    assert made.returncode == 0, made.stdout + made.stderr
    assert (work / "results" / "mine" / "manifest.json").is_file()    # ./results of the cwd

    from_wheel = _run([str(bin_dir / "octobench"), "leaderboard", "compare", "mine"], work, env)
    from_checkout = _run([str(BIN / "octobench"), "leaderboard", "compare", "mine", "--results",
                          str(work / "results")], ROOT, dict(os.environ))
    assert from_wheel.returncode == from_checkout.returncode == 0, from_wheel.stderr
    assert "| leaderboard |" in from_wheel.stdout and "no committed leaderboard" not in from_wheel.stdout
    assert from_wheel.stdout == from_checkout.stdout

    from_wheel = _run([str(bin_dir / "octobench"), "check", "--only", *UNITS], work, env)
    from_checkout = _run([str(BIN / "octobench"), "check", "--only", *UNITS], ROOT,
                         dict(os.environ))
    assert from_wheel.stdout == from_checkout.stdout, (from_wheel.stdout, from_checkout.stdout)
    assert from_wheel.returncode == from_checkout.returncode == 0, from_wheel.stdout
    assert "2 units, 19 metrics checked: all equal to the references" in from_wheel.stdout


def test_check_update_on_a_wheel_asks_for_a_reference_path(wheel_env):
    bin_dir, env, work = wheel_env
    done = _run([str(bin_dir / "octobench"), "check", "--update", "--only", UNITS[0]], work, env)
    assert done.returncode == 1 and "--reference PATH" in done.stderr, done.stderr
    done = _run([str(bin_dir / "octobench"), "check", "--update", "--only", UNITS[0],
                 "--reference", "mine.json"], work, env)
    assert done.returncode == 0 and (work / "mine.json").is_file(), done.stdout + done.stderr
