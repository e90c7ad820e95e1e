"""Shared fixtures of the reliability suite: one tiny trained run, copied where a test alters it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ttdp.cli import main


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """A 2-iteration run of the tiny preset (no periodic evaluation). Do not modify it."""
    out = tmp_path_factory.mktemp("rel") / "tiny"
    assert main(["train", "pusher", "--preset", "tiny", "--out", str(out), "--iterations", "2",
                 "--eval-every", "0", "--quiet"]) == 0
    return out


@pytest.fixture
def run_copy(tiny_run: Path, tmp_path: Path) -> Path:
    """A private copy of :func:`tiny_run` that a test may break."""
    dst = tmp_path / "run"
    shutil.copytree(tiny_run, dst)
    return dst
