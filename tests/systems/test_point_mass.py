"""Point mass with an obstacle: dynamics, reward terms, success criterion."""

from __future__ import annotations

import pytest
import torch

from ttdp.systems import point_mass as PM


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_step_moves_and_clamps(dtype):
    p = PM.PointMassParams(dt=0.1)
    s = torch.tensor([[0.0, 0.0], [0.95, -0.95]], dtype=dtype)
    a = torch.tensor([[1.0, -0.5], [1.0, -1.0]], dtype=dtype)
    s1 = PM.step(s, a, p)
    assert s1.dtype == dtype
    assert torch.allclose(s1[0], torch.tensor([0.1, -0.05], dtype=dtype))
    assert torch.allclose(s1[1], torch.tensor([1.0, -1.0], dtype=dtype))
    # Actions above the limit are clipped.
    assert torch.equal(PM.step(s, 5 * a, p), PM.step(s, (5 * a).clamp(-1, 1), p))


def test_reward_terms():
    p = PM.PointMassParams()
    goal = torch.tensor([p.goal], dtype=torch.float64)
    zero = torch.zeros(1, 2, dtype=torch.float64)
    assert float(PM.reward(goal, zero, p)) == 0.0
    centre = torch.tensor([p.obstacle], dtype=torch.float64)
    assert float(PM.obstacle_depth(centre, p)) == 1.0
    d_goal = float(torch.linalg.vector_norm(centre - goal)) / p.size
    assert float(PM.reward(centre, zero, p)) == pytest.approx(-(p.w_goal * d_goal + p.w_obstacle))
    assert float(PM.reward(goal, torch.ones(1, 2, dtype=torch.float64), p)) == pytest.approx(
        -2 * p.w_action
    )


def test_success_needs_goal_and_no_collision():
    p = PM.PointMassParams()
    gx, gy = p.goal
    ox, oy = p.obstacle
    traj = torch.tensor(
        [
            [[-0.8, 0.8], [-0.8, -0.8], [-0.8, 0.0]],
            [[0.0, 0.8], [0.0, -0.8], [ox, oy]],  # third passes through the obstacle
            [[gx, gy], [0.5, -0.5], [gx, gy]],  # second never reaches the goal
        ],
        dtype=torch.float64,
    )
    assert PM.success(traj, p).tolist() == [True, False, False]


@pytest.mark.parametrize("name", sorted(PM.PRESETS))
def test_presets(name):
    prob = PM.make_problem(name)
    pr = PM.PRESETS[name]
    assert prob.state_grid.shape == (pr.n_pos, pr.n_pos)
    assert prob.action_grid.shape == (pr.n_vel, pr.n_vel)
