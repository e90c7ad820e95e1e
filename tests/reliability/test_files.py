"""Run files that prove what they hold (issue 15, items 2, 3 and 7): content hashes, a
solution checked against run.json, damaged run.json / history.json, single-byte flips."""

from __future__ import annotations

import json
import os
import random
import shutil

import pytest
import torch

from ttdp._io import content_hash, remove_stale_temp_files
from ttdp.cli import main
from ttdp.dp import Solution
from ttdp.dp.checkpoint import CheckpointError
from ttdp.runs import RunError, load_policy, read_history, read_run
from ttdp.tt import Axis, Grid, rand
from ttdp.tt import io as ttio


def _same_solution(a: Solution, b: Solution) -> bool:
    def cores(t):
        return [c for c in t.cores]

    return (
        all(torch.equal(x, y) for x, y in zip(cores(a.V), cores(b.V), strict=True))
        and all(torch.equal(x, y) for x, y in zip(cores(a.A), cores(b.A), strict=True))
        and a.V.grid == b.V.grid and a.A.grid == b.A.grid
        and a.problem == b.problem and a.fingerprint == b.fingerprint
        and a.config == b.config and a.history == b.history
        and a.stop_reason == b.stop_reason and a.iterations == b.iterations
        and torch.equal(a.rng_state, b.rng_state)
    )


def _flips(n_bytes: int, count: int, seed: int) -> list[tuple[int, int]]:
    rng = random.Random(seed)
    return [(rng.randrange(n_bytes), 1 << rng.randrange(8)) for _ in range(count)]


def test_single_byte_flips_of_a_solution_load_identical_or_fail_in_one_line(tiny_run, tmp_path):
    """A sample of flips in CI; benchmarks/bench_corruption.py measures thousands."""
    src = tiny_run / "solution.pt"
    ref = Solution.load(src)
    data = src.read_bytes()
    bad = tmp_path / "flip.pt"
    failed = 0
    for pos, bit in _flips(len(data), 60, seed=15):
        b = bytearray(data)
        b[pos] ^= bit
        bad.write_bytes(bytes(b))
        try:
            got = Solution.load(bad)
        except CheckpointError as e:
            failed += 1
            assert "\n" not in str(e) and str(bad) in str(e), (pos, str(e))
            continue
        assert _same_solution(got, ref), f"flip at byte {pos} loaded other data"
    assert failed > 0  # the sample does hit bytes that matter


def test_flipped_tensor_byte_is_caught_by_the_hash(tiny_run, tmp_path):
    """A flip inside a core's raw float data unpickles fine; only the hash can tell."""
    src = tiny_run / "solution.pt"
    data = bytearray(src.read_bytes())
    core = Solution.load(src).A.cores[0].contiguous()
    needle = core.reshape(-1)[:4].numpy().tobytes()
    pos = bytes(data).find(needle)
    assert pos > 0
    data[pos + 3] ^= 0x10
    bad = tmp_path / "bad.pt"
    bad.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="sha256"):
        Solution.load(bad)
    # Without the hash (a file from before it existed) the same flip would load other numbers.
    state = torch.load(bad, weights_only=True)
    del state["sha256"]
    torch.save(state, bad)
    legacy = Solution.load(bad)
    assert not torch.equal(legacy.A.cores[0], core)


def test_tt_file_hash(tmp_path):
    g = torch.Generator().manual_seed(0)
    grid = Grid.of(Axis.uniform(0, 1, 6, name="x"), Axis.discrete([0, 1, 2], name="f"))
    tt = rand(grid.shape, 3, generator=g, grid=grid)
    path = tmp_path / "t.tt"
    ttio.save(tt, path, metadata={"a": 1})
    assert torch.equal(ttio.load(path).cores[1], tt.cores[1])
    state = torch.load(path, weights_only=True)
    state["cores"][1] = state["cores"][1] + 1e-9
    torch.save(state, path)
    with pytest.raises(ttio.TTFileError, match="sha256"):
        ttio.load(path)
    with pytest.raises(ttio.TTFileError, match="sha256"):
        ttio.load_metadata(path)
    del state["sha256"]  # legacy file: loads unverified
    torch.save(state, path)
    assert ttio.load(path).shape == tt.shape


def test_content_hash_distinguishes():
    a = {"x": [1, 2.0, "3"], "t": torch.zeros(3)}
    assert content_hash(a) == content_hash({"t": torch.zeros(3), "x": [1, 2.0, "3"]})
    for b in ({"x": [1, 2.0, "3"], "t": torch.zeros(3, dtype=torch.float64)},
              {"x": [1, 2.0, "3"], "t": torch.zeros(1, 3)},
              {"x": [1, 2, "3"], "t": torch.zeros(3)},
              {"x": ["1", 2.0, "3"], "t": torch.zeros(3)},
              {"x": [1, 2.0, "3"], "t": torch.tensor([0.0, -0.0, 0.0])}):
        assert content_hash(a) != content_hash(b)


def test_solution_of_another_run_is_refused(run_copy, tiny_run, capsys):
    """A solution of another preset (here: other solver settings) copied into a run."""
    run = read_run(run_copy)
    sol = Solution.load(run_copy / "solution.pt")
    other = sol.config.replace(value=dict(eps=0.5))
    Solution(sol.V, sol.A, sol.problem, sol.fingerprint, other, sol.history, sol.stop_reason,
             sol.iterations, sol.rng_state).save(run_copy / "solution.pt")
    with pytest.raises(RunError, match="does not belong to run.*value.eps"):
        load_policy(run_copy)
    assert main(["evaluate", str(run_copy), "--episodes", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ttdp: error:") and err.count("\n") == 1
    # another problem: a fingerprint that is not the preset's
    problem = dict(sol.problem, name="elsewhere")
    Solution(sol.V, sol.A, problem, "0123456789abcdef", sol.config, sol.history,
             sol.stop_reason, sol.iterations, sol.rng_state).save(run_copy / "solution.pt")
    with pytest.raises(RunError, match="does not belong.*elsewhere"):
        load_policy(run_copy)
    # run.json whose recorded fingerprint is not its preset's any more
    shutil.copy(tiny_run / "solution.pt", run_copy / "solution.pt")
    d = json.loads((run_copy / "run.json").read_text())
    d["fingerprint"] = "ffffffffffffffff"
    (run_copy / "run.json").write_text(json.dumps(d))
    with pytest.raises(RunError, match="no longer describes"):
        load_policy(run_copy)
    assert read_run(run_copy).fingerprint == "ffffffffffffffff" and run.fingerprint


@pytest.mark.parametrize("text", ["[]", "null", "3", '"x"', '{"format": "ttdp.run"}',
                                  '{"format": "ttdp.run", "system": "pusher", "preset": 7}',
                                  '{"format": "ttdp.run", "system": "pusher", "preset": "tiny",'
                                  ' "solver_overrides": []}',
                                  '{"format": "ttdp.run", "system": "pusher", "preset": "tiny",'
                                  ' "solver_overrides": {"eps_v": "x"}}',
                                  "\xff\xfe"])
def test_damaged_run_json_is_a_run_error(tmp_path, text):
    (tmp_path / "run.json").write_bytes(text.encode("latin-1"))
    with pytest.raises(RunError, match="corrupt run file"):
        read_run(tmp_path)


@pytest.mark.parametrize("text", ["[]", "null", "{}", '{"iterations": [], "evaluations": 3}',
                                  '{"iterations": [{}], "evaluations": []}',
                                  '{"iterations": [{"iteration": 1}], "evaluations": []}',
                                  '{"iterations": [], "evaluations": [{"iteration": "2"}]}',
                                  '{"iterations": [], "evaluations": [{"iteration": 2}]}'])
def test_damaged_history_is_a_run_error(run_copy, text):
    (run_copy / "history.json").write_text(text)
    with pytest.raises(RunError, match="corrupt history"):
        read_history(read_run(run_copy))


def test_damaged_history_fails_bench_in_one_line(run_copy, capsys):
    (run_copy / "history.json").write_text('{"iterations": [{"iteration": 1}], "evaluations": []}')
    assert main(["bench", str(run_copy)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ttdp: error: corrupt history") and err.count("\n") == 1


def test_stale_temp_files_are_removed_live_ones_kept(tmp_path):
    dead = tmp_path / ".checkpoint.pt.999999999.0a1b2c3d.tmp"
    live = tmp_path / f".history.json.{os.getpid()}.0a1b2c3d.tmp"
    other = tmp_path / ".notes.tmp"
    for f in (dead, live, other):
        f.write_bytes(b"x")
    assert remove_stale_temp_files(tmp_path) == [dead.name]
    assert live.exists() and other.exists() and not dead.exists()


def test_failed_resume_leaves_run_json_alone(run_copy, capsys):
    before = (run_copy / "run.json").read_bytes()
    # float32 changes the iterates: the checkpoint cannot be resumed with it
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(run_copy), "--resume",
               "--dtype", "float32", "--iterations", "5", "--quiet"])
    assert rc == 1 and "cannot resume" in capsys.readouterr().err
    assert (run_copy / "run.json").read_bytes() == before
    shutil.copy(run_copy / "checkpoint.pt", run_copy / "c.bak")
    (run_copy / "checkpoint.pt").write_bytes(b"junk")
    assert main(["train", "pusher", "--preset", "tiny", "--out", str(run_copy), "--resume",
                 "--iterations", "5", "--quiet"]) == 1
    assert "corrupt checkpoint" in capsys.readouterr().err
    assert (run_copy / "run.json").read_bytes() == before


def test_self_containing_structure_is_a_one_line_error(tiny_run, tmp_path):
    """A corrupt pickle can build a list that holds itself (found by bench_corruption.py)."""
    state = torch.load(tiny_run / "solution.pt", weights_only=True)
    loop: list = []
    loop.append(loop)
    for drop_hash in (False, True):
        s = dict(state, history=loop)
        if drop_hash:
            del s["sha256"]
        path = tmp_path / f"loop{drop_hash}.pt"
        torch.save(s, path)
        with pytest.raises(CheckpointError) as e:
            Solution.load(path)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="contains itself"):
        content_hash({"a": loop})
