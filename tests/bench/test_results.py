"""Run directories: resumable episode store, marl-eval export."""

import json

import pandas as pd
import pytest

from octobench.bench.core.metrics import KEY_COLUMNS, LONG_COLUMNS, long_format
from octobench.bench.core.results import (
    CorruptResultsError,
    EpisodeStore,
    export_marl_eval,
)
from tests.bench import synthetic_records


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
