"""Hybrid toy: discrete thrust directions with a continuous speed."""

from __future__ import annotations

import pytest
import torch

from ttdp.systems import hybrid_toy as HT


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_directions(dtype):
    p = HT.HybridToyParams(dt=0.1)
    s = torch.zeros(4, 2, dtype=dtype)
    a = torch.tensor([[0, 1.0], [1, 1.0], [2, 0.5], [3, 0.5]], dtype=dtype)
    s1 = HT.step(s, a, p)
    ref = torch.tensor([[0.1, 0], [0, 0.1], [-0.05, 0], [0, -0.05]], dtype=dtype)
    assert s1.dtype == dtype
    assert torch.allclose(s1, ref, atol=1e-6)


def test_speed_is_clipped_and_walls_clamp():
    p = HT.HybridToyParams(dt=0.1)
    s = torch.tensor([[0.99, 0.0]], dtype=torch.float64)
    s1 = HT.step(s, torch.tensor([[0, 5.0]], dtype=torch.float64), p)
    assert float(s1[0, 0]) == 1.0
    back = torch.tensor([[2, -1.0]], dtype=torch.float64)  # negative speed clips to 0
    s2 = HT.step(torch.zeros(1, 2, dtype=torch.float64), back, p)
    assert torch.equal(s2, torch.zeros(1, 2, dtype=torch.float64))


def test_reward_charges_the_odd_thrusters():
    p = HT.HybridToyParams()
    g = torch.tensor([p.goal, p.goal], dtype=torch.float64)
    a = torch.tensor([[0, 0.0], [1, 0.0]], dtype=torch.float64)
    r = HT.reward(g, a, p)
    assert float(r[0]) == 0.0 and float(r[1]) == pytest.approx(-p.w_switch)


def test_problem_has_a_discrete_axis():
    prob = HT.make_problem("tiny")
    assert prob.action_grid.discrete_mask == (True, False)
    assert prob.action_grid.axes[0].nodes == (0.0, 1.0, 2.0, 3.0)


def test_success():
    p = HT.HybridToyParams()
    traj = torch.tensor([[[0.0, 0.0], [0.0, 0.0]], [list(p.goal), [0.9, 0.9]]], dtype=torch.float64)
    assert HT.success(traj, p).tolist() == [True, False]
