"""Shared helpers of the dp tests: rollouts, random starts, cached solves."""

from __future__ import annotations

import functools
import math

import torch

from ttdp.dp import DenseConfig, DensePolicy, Policy, dense_value_iteration, solve
from ttdp.systems import hybrid_toy, pendulum, point_mass

SYSTEMS = {"pendulum": pendulum, "point_mass": point_mass, "hybrid_toy": hybrid_toy}


def rollout(problem, act, x0: torch.Tensor, steps: int) -> torch.Tensor:
    """Closed loop ``x_{t+1} = step(x_t, act(x_t))``; returns ``(steps + 1, N, n)``."""
    xs = [x0]
    x = x0
    for _ in range(steps):
        x = problem.step(x, act(x))
        xs.append(x)
    return torch.stack(xs)


def random_starts(name: str, n: int, seed: int) -> torch.Tensor:
    """Seeded starts: pendulum anywhere in angle with |omega| <= 2; point masses anywhere in
    the box (outside the obstacle)."""
    g = torch.Generator().manual_seed(seed)
    if name == "pendulum":
        th = torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi - math.pi
        om = torch.rand(n, generator=g, dtype=torch.float64) * 4 - 2
        return torch.stack([th, om], 1)
    x = (torch.rand(4 * n, 2, generator=g, dtype=torch.float64) * 2 - 1) * 0.95
    if name == "point_mass":
        x = x[point_mass.obstacle_depth(x, point_mass.PRESETS["tiny"].params) == 0]
    return x[:n]


@functools.cache
def tiny_solutions(name: str):
    """(problem, preset, TT solution, dense solution) of a system's tiny preset."""
    mod = SYSTEMS[name]
    pr = mod.PRESETS["tiny"]
    prob = mod.make_problem("tiny")
    sol = solve(prob, pr.solver)
    dense = dense_value_iteration(prob, DenseConfig(n_eval=10, tol=1e-10))
    return prob, pr, sol, dense


def success_rates(name: str, n: int = 200, seed: int = 7) -> tuple[float, float]:
    """Closed-loop success of the TT policy and of the dense policy from the same starts."""
    prob, pr, sol, dense = tiny_solutions(name)
    mod = SYSTEMS[name]
    steps = int(round(pr.horizon / pr.params.dt))
    x0 = random_starts(name, n, seed)
    tt_pol = Policy(sol)
    d_pol = DensePolicy(prob, dense, reward_scaling=pr.solver.reward_scaling)
    ok_tt = mod.success(rollout(prob, tt_pol.act, x0, steps), pr.params)
    ok_d = mod.success(rollout(prob, d_pol.act, x0, steps), pr.params)
    return float(ok_tt.double().mean()), float(ok_d.double().mean())
