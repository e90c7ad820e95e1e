"""Dense value iteration against known answers and a naive loop-based Bellman reference."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.dp import (
    DenseConfig,
    DensePolicy,
    DenseTooLarge,
    Problem,
    RewardScaling,
    SolveStop,
    dense_value_iteration,
    interpolate_dense,
    table_bytes,
)
from ttdp.tt import Axis, Grid, eval_points, from_dense


def chain_problem(n=11, gamma=0.9):
    """States 0..n-1 (h = 1), actions -1/0/+1 move exactly one node; reward -1 off the goal 0."""
    sg = Grid.of(Axis.uniform(0, n - 1, n, name="x"))
    ag = Grid.of(Axis.uniform(-1, 1, 3, name="u"))
    return Problem(
        "chain", sg, ag,
        step=lambda s, a: (s + a).clamp(0, n - 1),
        reward=lambda s, a: -(s[:, 0].abs() > 0.5).to(s.dtype),
        gamma=gamma, dt=0.5,
    )


def test_chain_known_answer():
    """V(x) = -(1 - gamma^x) / (1 - gamma): x steps of reward -1, then 0 forever."""
    p = chain_problem()
    sol = dense_value_iteration(p, DenseConfig(tol=1e-12))
    x = torch.arange(11, dtype=torch.float64)
    ref = -(1 - 0.9**x) / (1 - 0.9)
    assert sol.stop_reason is SolveStop.CONVERGED
    assert torch.allclose(sol.values, ref, atol=1e-10)
    # Greedy action: step left (-1) everywhere off the goal.
    assert torch.all(sol.policy[1:, 0] == -1)


def test_reward_scaling_dt_scales_values():
    p = chain_problem()
    a = dense_value_iteration(p, DenseConfig(tol=1e-12))
    b = dense_value_iteration(p, DenseConfig(tol=1e-12, reward_scaling=RewardScaling.DT))
    assert torch.allclose(b.values, 0.5 * a.values, atol=1e-10)


def test_modified_policy_iteration_same_fixed_point():
    p = toy_2d()
    a = dense_value_iteration(p, DenseConfig(tol=1e-11, n_eval=1))
    b = dense_value_iteration(p, DenseConfig(tol=1e-11, n_eval=8))
    assert b.iterations < a.iterations
    assert torch.allclose(a.values, b.values, atol=1e-8)


def toy_2d():
    """Periodic angle x velocity, continuous torque; off-grid next states (interpolation)."""
    sg = Grid.of(Axis.uniform(-math.pi, math.pi, 8, name="th", periodic=True),
                 Axis.uniform(-2, 2, 5, name="w"))
    ag = Grid.of(Axis.uniform(-1, 1, 3, name="u"))

    def step(s, a):
        w = s[:, 1] + 0.3 * (torch.sin(s[:, 0]) + a[:, 0])
        return torch.stack([s[:, 0] + 0.3 * w, w], 1)

    def reward(s, a):
        return -(1 - torch.cos(s[:, 0])) - 0.1 * s[:, 1] ** 2 - 0.05 * a[:, 0] ** 2

    def project(s):
        th = torch.remainder(s[:, 0] + math.pi, 2 * math.pi) - math.pi
        return torch.stack([th, s[:, 1].clamp(-2, 2)], 1)

    return Problem("toy2d", sg, ag, step, reward, gamma=0.8, dt=0.3, project=project)


def naive_value_iteration(p, iters):
    """Loop-based Bellman backups with hand-written bilinear interpolation (periodic x clamp)."""
    th_nodes = [-math.pi + k * 2 * math.pi / 8 for k in range(8)]
    w_nodes = [-2 + k for k in range(5)]
    acts = [-1.0, 0.0, 1.0]
    V = [[0.0] * 5 for _ in range(8)]

    def interp(V, th, w):
        h = 2 * math.pi / 8
        u = ((th + math.pi) / h) % 8
        i0 = int(math.floor(u)) % 8
        a = u - math.floor(u)
        i1 = (i0 + 1) % 8
        wc = min(max(w, -2.0), 2.0)
        j0 = min(int(math.floor(wc + 2)), 3)
        b = wc + 2 - j0
        return ((1 - a) * (1 - b) * V[i0][j0] + a * (1 - b) * V[i1][j0]
                + (1 - a) * b * V[i0][j0 + 1] + a * b * V[i1][j0 + 1])

    for _ in range(iters):
        new = [[0.0] * 5 for _ in range(8)]
        for i, th in enumerate(th_nodes):
            for j, w in enumerate(w_nodes):
                best = -1e300
                for u in acts:
                    s = torch.tensor([[th, w]], dtype=torch.float64)
                    a = torch.tensor([[u]], dtype=torch.float64)
                    s1 = p.step(s, a)[0]
                    q = float(p.reward(s, a)[0]) + p.gamma * interp(V, float(s1[0]), float(s1[1]))
                    best = max(best, q)
                new[i][j] = best
        V = new
    return torch.tensor(V, dtype=torch.float64)


def test_matches_naive_loops():
    p = toy_2d()
    sol = dense_value_iteration(p, DenseConfig(max_iterations=25, tol=0.0))
    ref = naive_value_iteration(p, 25)
    assert sol.iterations == 25
    assert torch.allclose(sol.values, ref, atol=1e-10)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_interpolation_matches_tt_eval(dtype):
    """Dense interpolation equals eval_points of the exact (full-rank) TT of the same tensor,
    including periodic wrap, clamping and discrete axes."""
    g = Grid.of(Axis.uniform(0, 1, 4, name="a"),
                Axis.uniform(-math.pi, math.pi, 5, name="b", periodic=True),
                Axis.discrete((2.0, -1.0, 5.0), name="c"))
    gen = torch.Generator().manual_seed(3)
    vals = torch.randn(g.shape, generator=gen, dtype=torch.float64)
    tt = from_dense(vals, eps=0.0, grid=g)
    pts = torch.stack([torch.rand(50, generator=gen) * 1.4 - 0.2,
                       torch.rand(50, generator=gen) * 20 - 10,
                       torch.tensor([2.0, -1.0, 5.0]).repeat(17)[:50]], 1).to(torch.float64)
    ref = eval_points(tt, pts)
    got = interpolate_dense(vals.to(dtype), g, pts.to(dtype))
    tol = 1e-12 if dtype == torch.float64 else 1e-5
    assert got.dtype == dtype
    assert torch.allclose(got.double(), ref, atol=tol)


def test_too_large_raises_before_allocating():
    p = toy_2d()
    need = table_bytes(p)
    with pytest.raises(DenseTooLarge, match="GiB"):
        dense_value_iteration(p, DenseConfig(memory_limit=need - 1))


def test_chunking_does_not_change_result():
    p = toy_2d()
    a = dense_value_iteration(p, DenseConfig(tol=1e-10))
    b = dense_value_iteration(p, DenseConfig(tol=1e-10, max_batch=7))
    assert torch.equal(a.values, b.values)


def test_dense_policy_on_grid_is_greedy_and_follows_dtype():
    p = chain_problem()
    sol = dense_value_iteration(p, DenseConfig(tol=1e-12))
    pol = DensePolicy(p, sol)
    s = torch.arange(1, 11, dtype=torch.float32).unsqueeze(1)
    a = pol.act(s)
    assert a.dtype == torch.float32 and a.shape == (10, 1)
    assert torch.all(a == -1)
    assert pol.act(torch.tensor([5.0], dtype=torch.float64)).shape == (1,)


def test_dense_policy_rejects_other_problem():
    sol = dense_value_iteration(chain_problem(), DenseConfig(tol=1e-12))
    with pytest.raises(ValueError, match="another problem"):
        DensePolicy(chain_problem(gamma=0.8), sol)
