"""Cart-pole: accelerations against the Lagrange equations, walls, reward; swing-up from the
bottom with the TT solver on the tiny preset."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.systems import cartpole as CP


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_accelerations_satisfy_lagrange_equations(dtype):
    """With the pole a uniform rod (I = m l^2 / 3 about its centre), theta from upright:
    (m_c + m_p) x'' + m_p l cos(th) th'' - m_p l sin(th) th'^2 = f
    m_p l cos(th) x'' + (4/3) m_p l^2 th'' - m_p g l sin(th) = 0."""
    p = CP.CartPoleParams(dt=1e-3, max_x=100.0)
    g = torch.Generator().manual_seed(0)
    n = 64
    s = torch.stack([torch.zeros(n), torch.randn(n, generator=g),
                     torch.rand(n, generator=g) * 6 - 3, torch.randn(n, generator=g) * 3], 1)
    s = s.to(dtype)
    f = (torch.rand(n, 1, generator=g) * 2 - 1).to(dtype) * p.max_force
    s1 = CP.step(s, f, p)
    xdd = (s1[:, 1] - s[:, 1]) / p.dt
    tdd = (s1[:, 3] - s[:, 3]) / p.dt
    th, om = s[:, 2], s[:, 3]
    mc, mp, l, gr = p.cart_mass, p.pole_mass, p.half_length, p.gravity
    e1 = (mc + mp) * xdd + mp * l * torch.cos(th) * tdd - mp * l * torch.sin(th) * om**2 - f[:, 0]
    e2 = mp * l * torch.cos(th) * xdd + 4 / 3 * mp * l**2 * tdd - mp * gr * l * torch.sin(th)
    tol = 1e-9 if dtype == torch.float64 else 2e-2
    assert float(e1.abs().max()) < tol and float(e2.abs().max()) < tol
    # Positions use the new velocities (semi-implicit Euler).
    assert torch.allclose(s1[:, 0], s[:, 0] + p.dt * s1[:, 1], atol=tol)


def test_wall_stops_the_cart():
    p = CP.CartPoleParams()
    s = torch.tensor([[p.max_x - 0.01, 3.0, 0.0, 0.0], [-p.max_x + 0.01, 3.0, 0.0, 0.0]],
                     dtype=torch.float64)
    s1 = CP.step(s, torch.zeros(2, 1, dtype=torch.float64), p)
    assert float(s1[0, 0]) == p.max_x and float(s1[0, 1]) == 0.0
    assert float(s1[1, 1]) > 0  # moving away from the far wall is untouched


def test_reward_and_success():
    p = CP.CartPoleParams()
    up = torch.zeros(1, 4, dtype=torch.float64)
    assert float(CP.reward(up, torch.zeros(1, 1, dtype=torch.float64), p)) == 0.0
    down = torch.tensor([[0.0, 0.0, math.pi, 0.0]], dtype=torch.float64)
    assert float(CP.reward(down, torch.zeros(1, 1, dtype=torch.float64), p)) < -9
    steps = int(round(1.0 / p.dt)) + 1
    held = torch.zeros(steps, 1, 4, dtype=torch.float64)
    dropped = held.clone()
    dropped[-1, 0, 2] = 1.0
    assert CP.success(torch.cat([held, dropped], 1), p).tolist() == [True, False]


def test_state_order_preset():
    prob = CP.make_problem("tiny", state_order=(2, 3, 0, 1))
    assert prob.tt_state_grid.names == ("theta", "theta_dot", "x", "x_dot")


def test_tt_policy_swings_up_from_the_bottom():
    """TT solver on the tiny preset (7 x 7 x 21 x 15 states, 5 forces); closed loop from the
    bottom (and three perturbed bottom starts) must hold the pole within 0.3 rad of upright
    over the last second of an 8 s rollout."""
    from ttdp.dp import Policy, solve

    pr = CP.PRESETS["tiny"]
    prob = CP.make_problem("tiny")
    sol = solve(prob, pr.solver)
    pol = Policy(sol)
    x = torch.tensor([[0.0, 0.0, math.pi, 0.0], [0.0, 0.0, math.pi - 1e-3, 0.0],
                      [0.5, 0.0, -math.pi + 0.1, 0.0], [-0.5, 0.2, 3.0, 0.3]],
                     dtype=torch.float64)
    traj = [x]
    for _ in range(int(round(pr.horizon / pr.params.dt))):
        x = prob.step(x, pol.act(x))
        traj.append(x)
    ok = CP.success(torch.stack(traj), pr.params)
    assert ok.all(), ok.tolist()
