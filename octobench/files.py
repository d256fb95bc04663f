"""The one atomic writer and the one versioned-artifact loader, for every file octobench writes
(results, leaderboards, checkpoints, the NN-ES weights, the workspace, animations).

A write goes to a temporary file in the target's folder, is flushed to disk (fsync), then
renamed over the target, so an interrupted run leaves the old file or the new one, never half
of one. Standard library only, so every layer may use it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to (any writer that takes a file name); on a
    clean exit it is fsynced and renamed over ``path``, on an error removed. The file gets the
    mode a plain ``open`` would give (mkstemp's 0600 would otherwise survive the rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded with ``encoding``."""
    return atomic_write_bytes(path, text.encode(encoding))


def load_versioned(path: str | os.PathLike[str], read: Callable[[Path], Mapping[str, Any]], *,
                   what: str, version: int | tuple[int, ...],
                   error: type[Exception] = ValueError) -> Mapping[str, Any]:
    """``read(path)``, a mapping that holds ``format_version``, checked against ``version`` (one
    format, or the formats this octobench reads).

    Whatever goes wrong (a missing, corrupt or truncated file, a file of another kind, another
    format version) raises ``error`` naming the file and ``what`` it should have been."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{path} does not exist (expected a {what})")
    try:
        payload = read(path)
        found = payload["format_version"]
    except Exception as exc:  # noqa: BLE001 - readers raise many types on corrupt files
        raise error(f"{path} is corrupt or not a readable {what}: {exc}") from exc
    readable = version if isinstance(version, tuple) else (version,)
    if int(found) not in readable:
        formats = " or ".join(map(str, readable))
        raise error(f"{path} has {what} format {found}; this octobench reads format {formats}")
    return payload
