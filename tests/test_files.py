"""The one atomic writer and versioned-artifact loader (octobench.files)."""

import json

import pytest

from octobench import files
from octobench.files import atomic_path, atomic_write_bytes, atomic_write_text, load_versioned


def test_atomic_writes_replace_and_leave_no_temp_files(tmp_path):
    path = tmp_path / "sub" / "a.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "two")
    atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01")
    with atomic_path(tmp_path / "c.json") as tmp:
        tmp.write_text("{}")
    assert path.read_text() == "two" and (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["a.txt", "b.bin", "c.json"]
    assert (path.stat().st_mode & 0o777) == ((tmp_path / "c.json").stat().st_mode & 0o777) != 0o600


def test_failed_atomic_write_keeps_old_file_and_cleans_up(tmp_path, monkeypatch):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "old")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(files.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(path, "new")
    with pytest.raises(OSError, match="disk full"), atomic_path(path) as tmp:
        tmp.write_text("new")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def _read_json(path):
    return json.loads(path.read_text())


def test_load_versioned_names_the_file_and_what_is_wrong(tmp_path):
    good, old, other, broken = (tmp_path / n for n in ("good.json", "old.json", "other.json", "broken.json"))
    good.write_text(json.dumps({"format_version": 2, "x": 1}))
    old.write_text(json.dumps({"format_version": 1}))
    other.write_text(json.dumps({"weights": []}))
    broken.write_text('{"format_vers')
    assert load_versioned(good, _read_json, what="thing", version=2)["x"] == 1
    cases = {old: "has thing format 1; this octobench reads format 2",
             other: "corrupt or not a readable thing", broken: "corrupt or not a readable thing",
             tmp_path / "missing.json": "does not exist"}
    for path, message in cases.items():
        with pytest.raises(ValueError, match=path.name) as err:
            load_versioned(path, _read_json, what="thing", version=2)
        assert message in str(err.value)

    class ThingError(ValueError):
        pass

    with pytest.raises(ThingError):
        load_versioned(old, _read_json, what="thing", version=2, error=ThingError)
