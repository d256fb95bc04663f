"""Run directories: manifest, resumable episode store, marl-eval export."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from octobench.bench import results
from octobench.bench.metrics import KEY_COLUMNS, LONG_COLUMNS, long_format
from octobench.bench.results import (
    CorruptResultsError,
    EpisodeStore,
    export_marl_eval,
    read_manifest,
    write_manifest,
)
from tests.bench import synthetic_records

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
    monkeypatch.setattr(results.subprocess, "run", fake_git({"rev-parse": (0, "abc123\n"),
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

    monkeypatch.setattr(results.subprocess, "run", no_git if outputs is None else fake_git(outputs))
    manifest = write_manifest(tmp_path / "r", {"config": {}, "seeds": []})
    assert manifest["git"] == {"commit": None, "dirty": None} and manifest["wall_time_s"] is None
    with pytest.raises(KeyError, match="config"):
        write_manifest(tmp_path / "r", {"seeds": []})


def units(records):
    out = {}
    for r in records:
        out.setdefault((r["env_id"], r["policy"], r["train_seed"]), []).append(r)
    return list(out.values())


def test_store_resumes_and_round_trips(tmp_path):
    records = synthetic_records(env_ids=("octobench/forage-1arm-v0", "octobench/forage-2arm-v0"), episodes=6)
    chunks = units(records)
    store = EpisodeStore(tmp_path)
    assert store.done_keys() == set() and store.frame().empty
    for chunk in chunks[:3]:
        store.append(chunk)
    store.append(chunks[3][:2])  # a unit stored in two appends
    store.append(chunks[3][2:])
    resumed = EpisodeStore(tmp_path)
    want = {tuple(r[k] for k in KEY_COLUMNS) for chunk in chunks[:4] for r in chunk}
    assert resumed.done_keys() == want == store.done_keys()
    for chunk in chunks[4:]:
        resumed.append(chunk)
    frame = EpisodeStore(tmp_path).frame()
    assert tuple(frame.columns) == LONG_COLUMNS
    pd.testing.assert_frame_equal(frame, long_format(records))  # NaN survives the JSON round trip
    assert len(list((tmp_path / "episodes").iterdir())) == len(chunks)  # one file per unit, no temp files
    with pytest.raises(ValueError, match="already stored"):
        resumed.append(chunks[0][:1])


def test_store_rejects_bad_records(tmp_path):
    record = synthetic_records(episodes=1)[0]
    with pytest.raises(KeyError, match="steps"):
        EpisodeStore(tmp_path).append([{k: v for k, v in record.items() if k != "steps"}])


@pytest.mark.parametrize("cut", ["mid_line", "line_boundary", "empty"])
def test_truncated_file_raises_naming_it(tmp_path, cut):
    store = EpisodeStore(tmp_path)
    store.append(synthetic_records(policies={"ppo": (0,)}, episodes=5))
    (path,) = (tmp_path / "episodes").iterdir()
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    cuts = {"mid_line": text[: len(text) // 2], "line_boundary": "".join(lines[:3]), "empty": ""}
    path.write_text(cuts[cut])
    with pytest.raises(CorruptResultsError, match=path.name):
        EpisodeStore(tmp_path)


def test_export_marl_eval(tmp_path):
    df = long_format(synthetic_records(policies={"random": (-1,), "PPO": (0, 1)}, episodes=4))
    data = export_marl_eval(df, tmp_path / "marl.json")
    assert json.loads((tmp_path / "marl.json").read_text()) == json.loads(json.dumps(data))
    tasks = data["octobench"]
    assert list(tasks) == ["forage-1arm-v0"] and set(tasks["forage-1arm-v0"]) == {"random", "ppo"}
    assert set(tasks["forage-1arm-v0"]["ppo"]) == {"seed_0", "seed_1"}
    metrics = tasks["forage-1arm-v0"]["ppo"]["seed_1"]["absolute_metrics"]
    want = df[(df.policy == "PPO") & (df.train_seed == 1) & (df.metric == "net_energy")]
    want = want.sort_values("episode_seed")
    assert metrics["net_energy"] == want["value"].tolist() and len(metrics["food_collected_pct"]) == 4
