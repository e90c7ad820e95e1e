"""Pendulum: dynamics against the ODE, energy of the undamped swing, reward, presets."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.systems import pendulum as P


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("n", [1, 17])
def test_step_is_the_semi_implicit_euler_of_the_ode(dtype, n):
    p = P.PendulumParams(damping=0.3, mass=1.5, length=0.7, dt=0.02)
    g = torch.Generator().manual_seed(n)
    s = torch.stack([torch.rand(n, generator=g) * 6 - 3, torch.randn(n, generator=g)], 1).to(dtype)
    u = (torch.rand(n, 1, generator=g) * 2 - 1).to(dtype) * p.max_torque
    s1 = P.step(s, u, p)
    assert s1.shape == (n, 2) and s1.dtype == dtype
    acc = p.gravity / p.length * torch.sin(s[:, 0]) + (u[:, 0] - p.damping * s[:, 1]) / (
        p.mass * p.length**2
    )
    tol = 1e-10 if dtype == torch.float64 else 1e-4
    assert torch.allclose((s1[:, 1] - s[:, 1]) / p.dt, acc, atol=tol * 100)
    dth = P.wrap_angle(s1[:, 0] - s[:, 0] - p.dt * s1[:, 1])
    assert torch.allclose(dth, torch.zeros_like(dth), atol=tol * 10)
    assert bool(((s1[:, 0] >= -math.pi) & (s1[:, 0] < math.pi)).all())


def test_torque_is_clipped():
    p = P.PendulumParams()
    s = torch.zeros(1, 2, dtype=torch.float64)
    a = P.step(s, torch.tensor([[100.0]], dtype=torch.float64), p)
    b = P.step(s, torch.tensor([[p.max_torque]], dtype=torch.float64), p)
    assert torch.equal(a, b)


def test_undamped_energy_stays_bounded():
    """Semi-implicit Euler keeps the energy of the frictionless pendulum within O(dt)."""
    p = P.PendulumParams(damping=0.0, dt=0.005)
    s = torch.tensor([[2.5, 0.0], [0.3, 1.0]], dtype=torch.float64)
    u = torch.zeros(2, 1, dtype=torch.float64)

    def energy(s):
        kinetic = 0.5 * p.mass * p.length**2 * s[:, 1] ** 2
        return kinetic + p.mass * p.gravity * p.length * torch.cos(s[:, 0])

    e0 = energy(s)
    worst = torch.zeros(2, dtype=torch.float64)
    for _ in range(2000):
        s = P.step(s, u, p)
        worst = torch.maximum(worst, (energy(s) - e0).abs())
    assert bool((worst < 0.02 * p.mass * p.gravity * p.length).all())


def test_reward_is_zero_only_upright_at_rest():
    p = P.PendulumParams()
    s = torch.tensor([[0.0, 0.0], [2 * math.pi, 0.0], [0.1, 0.0], [0.0, 0.5]], dtype=torch.float64)
    a = torch.tensor([[0.0], [0.0], [0.0], [0.0]], dtype=torch.float64)
    r = P.reward(s, a, p)
    assert r[0] == 0 and abs(float(r[1])) < 1e-20
    assert bool((r[2:] < 0).all())
    assert float(P.reward(s[:1], torch.tensor([[1.0]], dtype=torch.float64), p)) < 0


def test_success_criterion():
    p = P.PendulumParams()
    traj = torch.tensor([[[3.0, 0.0], [3.0, 0.0]], [[0.1, 0.2], [1.0, 0.0]]], dtype=torch.float64)
    assert P.success(traj, p).tolist() == [True, False]


@pytest.mark.parametrize("name", sorted(P.PRESETS))
def test_presets_build_valid_problems(name):
    prob = P.make_problem(name)
    pr = P.PRESETS[name]
    assert prob.state_grid.shape == (pr.n_theta, pr.n_omega)
    assert prob.state_grid.axes[0].periodic
    assert prob.action_grid.shape == (pr.n_torque,)
    assert prob.gamma == pr.gamma


def test_make_problem_overrides_and_errors():
    assert P.make_problem("tiny", n_theta=9).state_grid.shape[0] == 9
    with pytest.raises(ValueError, match="preset"):
        P.make_problem("nope")
