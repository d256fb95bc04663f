"""Fixtures shared by the test suite."""

from __future__ import annotations

import pytest

from octobench import provenance

#: What :func:`fake_git` makes ``provenance.git_info`` return.
FAKE_GIT = {"commit": "0123abc", "dirty": False}


@pytest.fixture
def fake_git(monkeypatch) -> dict:
    """``provenance.git_info`` returns :data:`FAKE_GIT` (the manifests record it), so no test runs
    git on the work tree; the fixture's value is that dict."""
    monkeypatch.setattr(provenance, "git_info", lambda repo_dir=None: dict(FAKE_GIT))
    return dict(FAKE_GIT)


@pytest.fixture
def in_tmp(tmp_path, monkeypatch, fake_git):
    """The test runs in its own tmp directory (``results/`` lands there), with :func:`fake_git`;
    the committed leaderboards and runs are found through the package, not there."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
