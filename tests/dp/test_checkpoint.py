"""Checkpoints: atomic files, exact resume, clear errors for foreign or corrupt files."""

from __future__ import annotations

import os

import pytest
import torch

from ttdp.dp import (
    CheckpointError,
    ConfigMismatch,
    ProblemMismatch,
    Solution,
    SolverConfig,
    SolveStop,
    load_checkpoint,
    solve,
)
from ttdp.systems import pendulum

CFG = SolverConfig(eps_v=1e-4, eps_a=1e-4, max_rank_v=12, max_rank_a=12, n_v=2,
                   max_iterations=5, delta_max=0.0, seed=11)


def problem(**kw):
    return pendulum.make_problem("tiny", n_theta=12, n_omega=11, n_torque=5, **kw)


def same_tt(a, b):
    return a.shape == b.shape and a.ranks == b.ranks and all(
        torch.equal(x, y) for x, y in zip(a.cores, b.cores, strict=True)
    )


def test_resume_reproduces_uninterrupted_run(tmp_path):
    prob = problem()
    full = solve(prob, CFG)
    path = tmp_path / "run.ckpt"
    part = solve(prob, CFG, callback=lambda r: r.iteration == 2, checkpoint=path)
    assert part.stop_reason is SolveStop.CALLBACK
    ck = load_checkpoint(path)
    assert ck.iteration == 2 and ck.rng_state is not None and len(ck.history) == 2
    rest = solve(prob, CFG, resume=path, checkpoint=path)
    assert rest.iterations == full.iterations == 5
    assert same_tt(rest.V, full.V) and same_tt(rest.A, full.A)
    assert [r.delta for r in rest.history] == [r.delta for r in full.history]
    assert [r.ranks_a for r in rest.history] == [r.ranks_a for r in full.history]
    assert load_checkpoint(path).stop_reason is SolveStop.MAX_ITERATIONS
    # Only the checkpoint itself is left in the directory (temp files renamed away).
    assert os.listdir(tmp_path) == ["run.ckpt"]


def test_resume_may_extend_max_iterations(tmp_path):
    prob = problem()
    path = tmp_path / "c.ckpt"
    solve(prob, CFG.replace(max_iterations=1), checkpoint=path)
    longer = solve(prob, CFG.replace(max_iterations=3), resume=path)
    ref = solve(prob, CFG.replace(max_iterations=3))
    assert longer.iterations == 3 and same_tt(longer.V, ref.V)


def test_checkpoint_from_other_problem_or_config_is_refused(tmp_path):
    path = tmp_path / "c.ckpt"
    solve(problem(), CFG.replace(max_iterations=1), checkpoint=path)
    with pytest.raises(ProblemMismatch, match="state_grid"):
        solve(pendulum.make_problem("tiny", n_theta=14, n_omega=11, n_torque=5), CFG, resume=path)
    with pytest.raises(ProblemMismatch, match="gamma"):
        solve(problem(gamma=0.9), CFG, resume=path)
    with pytest.raises(ConfigMismatch, match="eps_v"):
        solve(problem(), CFG.replace(eps_v=1e-3), resume=path)
    with pytest.raises(ConfigMismatch, match="seed"):
        solve(problem(), CFG.replace(seed=3), resume=path)


def test_corrupt_and_foreign_files(tmp_path):
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(bad)
    other = tmp_path / "other.pt"
    torch.save({"format": "something"}, other)
    with pytest.raises(CheckpointError, match="not a ttdp solver file"):
        load_checkpoint(other)
    with pytest.raises(CheckpointError, match="no such file"):
        load_checkpoint(tmp_path / "missing.ckpt")
    path = tmp_path / "c.ckpt"
    solve(problem(), CFG.replace(max_iterations=1), checkpoint=path)
    state = torch.load(path, weights_only=True)
    state["V"]["cores"][0] = state["V"]["cores"][0][:, :3]
    torch.save(state, bad)
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(bad)


def test_solution_save_load_round_trip(tmp_path):
    prob = problem()
    sol = solve(prob, CFG.replace(max_iterations=2))
    sol.save(tmp_path / "s.ttdp", history=tmp_path / "h.json")
    back = Solution.load(tmp_path / "s.ttdp")
    assert same_tt(back.V, sol.V) and same_tt(back.A, sol.A)
    assert back.config == sol.config and back.fingerprint == prob.fingerprint
    assert back.stop_reason is SolveStop.MAX_ITERATIONS and back.iterations == 2
    assert [r.delta for r in back.history] == [r.delta for r in sol.history]
    assert (tmp_path / "h.json").exists()
    f32 = Solution.load(tmp_path / "s.ttdp", dtype=torch.float32)
    assert f32.V.dtype == torch.float32


def test_config_fields_added_later_take_their_defaults(tmp_path):
    """A checkpoint written before a config field existed resumes if the field is default."""
    path = tmp_path / "c.ckpt"
    solve(problem(), CFG.replace(max_iterations=1), checkpoint=path)
    state = torch.load(path, weights_only=True)
    del state["config"]["retry_factor"]
    del state["sha256"]  # files of that age carry no content hash either
    torch.save(state, path)
    assert solve(problem(), CFG.replace(max_iterations=2), resume=path).iterations == 2
    with pytest.raises(ConfigMismatch, match="retry_factor"):
        solve(problem(), CFG.replace(retry_factor=3.0), resume=path)
