"""Executors: chunked evaluation in order, retries of failed workers, no dropped points, and the
same value function whichever executor evaluates the dynamics."""

import os
from dataclasses import replace
from functools import partial
from pathlib import Path

import pytest
import torch

from ttdp.dp import solve
from ttdp.dp.executors import (
    DistributedStep,
    ExecutorError,
    ExecutorStats,
    InProcessExecutor,
    PoolExecutor,
    evaluate_chunked,
)
from ttdp.systems import pendulum
from ttdp.systems.pendulum import step as pendulum_step

F64 = torch.float64


def _batch(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 2, generator=g, dtype=F64), torch.randn(n, 1, generator=g, dtype=F64)


def _affine(states, actions):  # row-wise, so any chunking gives the same numbers
    return states * 2.0 + actions


class Flaky:
    """Fails the first ``fails`` calls (counted in this object: in-process only)."""

    def __init__(self, fails):
        self.fails = fails

    def __call__(self, states, actions):
        if self.fails > 0:
            self.fails -= 1
            raise RuntimeError("worker lost")
        return _affine(states, actions)


class CrashOnce:
    """Kills its worker process the first time any worker runs it (marker file)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __call__(self, states, actions):
        if not os.path.exists(self.marker):
            Path(self.marker).write_text("crashed")
            os._exit(3)
        return _affine(states, actions)


def _always_fails(states, actions):
    raise ValueError("simulator diverged")


def _short(states, actions):
    return states[:-1]


@pytest.mark.parametrize("chunk", [1, 7, 64, 1000])
def test_chunks_are_gathered_in_order(chunk):
    s, a = _batch(64)
    st = ExecutorStats()
    out = evaluate_chunked(InProcessExecutor(), _affine, s, a, chunk_size=chunk, stats=st)
    assert torch.equal(out, _affine(s, a))
    assert st.points == 64 and st.chunks == -(-64 // chunk) and st.retries == 0


def test_failed_chunks_are_retried_and_nothing_is_dropped():
    s, a = _batch(30)
    step = DistributedStep(Flaky(2), chunk_size=10, max_retries=2)
    assert torch.equal(step(s, a), _affine(s, a))
    assert step.stats.retries == 2 and len(step.stats.errors) == 2


def test_a_chunk_failing_every_try_raises_with_its_points():
    s, a = _batch(25)
    with pytest.raises(ExecutorError, match=r"points 0\.\.9 failed 2 times.*worker lost"):
        evaluate_chunked(InProcessExecutor(), Flaky(100), s, a, chunk_size=10, max_retries=1)
    with pytest.raises(ExecutorError, match="simulator diverged"):
        evaluate_chunked(InProcessExecutor(), _always_fails, s, a, chunk_size=10, max_retries=0)
    with pytest.raises(ExecutorError, match="expected 10 rows"):
        evaluate_chunked(InProcessExecutor(), _short, s, a, chunk_size=10, max_retries=0)


def test_pool_matches_in_process_and_survives_a_crashed_worker(tmp_path):
    params = pendulum.PRESETS["tiny"].params
    fn = partial(pendulum_step, params=params)
    s, a = _batch(200, seed=1)
    ref = fn(s, a)
    pool = PoolExecutor(2)
    try:
        step = DistributedStep(fn, pool, chunk_size=50)
        assert torch.equal(step(s, a), ref)
        crash = DistributedStep(CrashOnce(tmp_path / "m"), pool, chunk_size=50, max_retries=3)
        assert torch.equal(crash(s, a), _affine(s, a))
        assert crash.stats.retries >= 1
    finally:
        pool.close()


def _values(executor):
    pr = pendulum.PRESETS["tiny"]
    base = pendulum.make_problem(pr)
    dist = DistributedStep(partial(pendulum_step, params=pr.params), executor, chunk_size=4096)
    problem = replace(base, step=dist)
    sol = solve(problem, pr.solver.replace(max_iterations=2))
    grid = problem.tt_state_grid
    idx = grid.random_indices(500, torch.Generator().manual_seed(3))
    from ttdp.tt import eval_points

    return eval_points(sol.V, grid.values(idx)), dist.stats


@pytest.fixture(scope="module")
def reference():
    return _values(InProcessExecutor())


def test_pool_gives_the_same_value_function_as_in_process(reference):
    v_ref, st_ref = reference
    pool = PoolExecutor(2)
    try:
        v_pool, st_pool = _values(pool)
    finally:
        pool.close()
    assert st_pool.points == st_ref.points > 0 and st_pool.chunks > st_pool.calls
    assert torch.equal(v_pool, v_ref)


def test_ray_gives_the_same_value_function_as_in_process(reference):
    pytest.importorskip("ray")
    from ttdp.dp.executors import RayExecutor

    v_ref, _ = reference
    ex = RayExecutor(2)
    try:
        v_ray, st = _values(ex)
    finally:
        ex.close()
    assert st.retries == 0 and st.chunks > st.calls
    assert torch.equal(v_ray, v_ref)
