"""Shared fixtures of the reliability suite: one tiny trained run, copied where a test alters it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ttdp.cli import main

TINY_ARGS = ["--preset", "tiny", "--iterations", "2", "--eval-every", "2", "--eval-episodes", "1"]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """A 2-iteration run of the tiny preset, evaluated (1 episode) after iteration 2; made with
    :data:`TINY_ARGS`. Do not modify it."""
    out = tmp_path_factory.mktemp("rel") / "tiny"
    assert main(["train", "pusher", "--out", str(out), *TINY_ARGS, "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def tiny_args() -> list[str]:
    """The ``ttdp train`` arguments :func:`tiny_run` was made with (after ``--out DIR``)."""
    return list(TINY_ARGS)


@pytest.fixture
def run_copy(tiny_run: Path, tmp_path: Path) -> Path:
    """A private copy of :func:`tiny_run` that a test may break."""
    dst = tmp_path / "run"
    shutil.copytree(tiny_run, dst)
    return dst
