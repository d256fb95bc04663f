"""Provenance: the run manifest's git entry, package versions and its atomic write."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from octobench import provenance
from octobench.bench.core.results import read_manifest
from octobench.provenance import write_manifest

REAL_RUN = subprocess.run


def fake_git(outputs: dict[str, tuple[int, str]]):
    """A stand-in for subprocess.run answering git commands (git is never run on the work tree)."""
    def run(args, **kwargs):
        if args[0] != "git":
            return REAL_RUN(args, **kwargs)  # e.g. platform's `uname -p`
        assert kwargs["env"]["GIT_OPTIONAL_LOCKS"] == "0"
        code, out = outputs[args[1]]
        return subprocess.CompletedProcess(args, code, stdout=out, stderr="")
    return run


def test_manifest_has_the_keys(tmp_path, monkeypatch):
    monkeypatch.setattr(provenance.subprocess, "run", fake_git({"rev-parse": (0, "abc123\n"),
                                                             "status": (0, " M octobench/x.py\n")}))
    run_dir = tmp_path / "run-1"
    config = {"episodes": 100, "gamma": np.float64(5.0), "out": Path("results"), "seeds": (0, 1)}
    written = write_manifest(run_dir, {"config": config, "seeds": {"train": [0, 1], "episodes": [0, 99]},
                                       "wall_time_s": 12.5})
    manifest = read_manifest(run_dir)
    assert manifest == written
    keys = {"run_id", "created", "git", "python", "packages", "config", "seeds", "wall_time_s"}
    assert keys <= set(manifest)
    assert manifest["run_id"] == "run-1" and manifest["wall_time_s"] == 12.5
    assert manifest["git"] == {"commit": "abc123", "dirty": True}
    assert {"numpy", "numba", "torch", "pettingzoo", "rsl-rl-lib", "pandas"} <= set(manifest["packages"])
    assert manifest["packages"]["numpy"] == np.__version__
    assert manifest["config"]["gamma"] == 5.0 and manifest["config"]["out"] == "results"
    assert not [p for p in run_dir.iterdir() if p.name != "manifest.json"]


@pytest.mark.parametrize("outputs", [None, {"rev-parse": (128, "")}])
def test_manifest_tolerates_missing_git(tmp_path, monkeypatch, outputs):
    def no_git(args, **kwargs):
        if args[0] != "git":
            return REAL_RUN(args, **kwargs)
        raise FileNotFoundError("git")

    monkeypatch.setattr(provenance.subprocess, "run", no_git if outputs is None else fake_git(outputs))
    manifest = write_manifest(tmp_path / "r", {"config": {}, "seeds": []})
    assert manifest["git"] == {"commit": None, "dirty": None} and manifest["wall_time_s"] is None
    with pytest.raises(KeyError, match="config"):
        write_manifest(tmp_path / "r", {"seeds": []})
