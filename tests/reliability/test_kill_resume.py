"""kill -9 during ``ttdp train`` (mid-iteration and mid periodic evaluation), then ``--resume``:
the same iterates, the same history and no evaluation record lost (issue 15, item 7)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ttdp.cli import main
from ttdp.dp import Solution

TIMING = ("seconds", "total_seconds")


def _train_until(out: Path, args: list[str], marker: str, resume: bool) -> None:
    """Run ``ttdp train`` in a subprocess and SIGKILL it as soon as it prints ``marker``."""
    argv = [sys.executable, "-m", "ttdp.cli", "train", "pusher", "--out", str(out), *args]
    if resume:
        argv.append("--resume")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env)
    try:
        for line in p.stdout:
            if marker in line:
                os.kill(p.pid, signal.SIGKILL)
                break
        p.wait(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == -signal.SIGKILL, (marker, p.returncode, p.stderr.read())


def _untimed(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in records]


def test_kill_mid_iteration_and_mid_evaluation_then_resume(
    tmp_path: Path, tiny_run: Path, tiny_args: list[str]
) -> None:
    ref = tiny_run  # the uninterrupted run, same arguments
    run = tmp_path / "run"
    # 1. killed while iteration 2 computes (iteration 1 is checkpointed)
    _train_until(run, tiny_args, "[it   1/2]", resume=False)
    # 2. resumed, killed during the periodic evaluation after iteration 2 (the solver has
    #    already checkpointed iteration 2, so only the run layer can recover the record)
    _train_until(run, tiny_args, "[it   2/2]", resume=True)
    if (run / "history.json").exists():  # the record of the killed evaluation is not there
        assert json.loads((run / "history.json").read_text())["evaluations"] == []
    # 3. resumed to the end
    assert main(["train", "pusher", "--out", str(run), *tiny_args, "--resume", "--quiet"]) == 0

    a, b = Solution.load(run / "solution.pt"), Solution.load(ref / "solution.pt")
    assert a.iterations == b.iterations == 2
    for x, y in zip(a.V.cores + a.A.cores, b.V.cores + b.A.cores, strict=True):
        assert torch.equal(x, y)
    assert torch.equal(a.rng_state, b.rng_state)
    ha = json.loads((run / "history.json").read_text())
    hb = json.loads((ref / "history.json").read_text())
    assert [e["iteration"] for e in ha["evaluations"]] == [2]
    assert _untimed(ha["evaluations"]) == _untimed(hb["evaluations"])
    assert _untimed(ha["iterations"]) == _untimed(hb["iterations"])
    assert not [f for f in os.listdir(run) if f.endswith(".tmp")]


def test_corrupt_history_does_not_block_resume(tmp_path: Path, tiny_run: Path, capsys) -> None:
    run = tmp_path / "run"
    run.mkdir()
    for f in ("run.json", "checkpoint.pt"):
        (run / f).write_bytes((tiny_run / f).read_bytes())
    (run / "history.json").write_text('{"iterations": [1, 2')  # torn
    stale = run / ".checkpoint.pt.999999999.00000000.tmp"  # from a killed write
    stale.write_bytes(b"partial")
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(run), "--resume",
               "--iterations", "3", "--eval-every", "0", "--quiet"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "ttdp: warning: corrupt history" in err and err.count("\n") == 1
    hist = json.loads((run / "history.json").read_text())
    assert [r["iteration"] for r in hist["iterations"]] == [1, 2, 3]
    assert (run / "history.json.corrupt").read_text() == '{"iterations": [1, 2'
    assert not stale.exists()


@pytest.mark.skipif(os.environ.get("TTDP_SLOW_TESTS") != "1",
                    reason="slow (2-7 min on a shared 2-core machine): set TTDP_SLOW_TESTS=1")
def test_kill_during_experiments_then_rerun(tmp_path: Path, tiny_run: Path) -> None:
    out = tmp_path / "exp"
    argv = [sys.executable, "-m", "ttdp.cli", "experiments", str(tiny_run), "--out", str(out),
            "--episodes", "2"]
    ref = subprocess.run(argv[:-4] + ["--out", str(tmp_path / "ref"), "--episodes", "2"],
                         capture_output=True, text=True, timeout=600)
    assert ref.returncode == 0, ref.stderr
    for delay in (4.0, 12.0):
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            p.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
        # whatever was written is complete (atomic writes): report and results agree or are absent
        if (out / "results.json").exists():
            json.loads((out / "results.json").read_text())
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr

    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k not in ("seconds", "run")}
        return d

    a = json.loads((out / "results.json").read_text())
    b = json.loads((tmp_path / "ref" / "results.json").read_text())
    assert strip(a) == strip(b)
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]
