"""The pushing task as a DP problem, its training presets, and the optional boundary penalty."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.dp import Problem
from ttdp.systems import pusher_slider as ps
from ttdp.systems.pusher_slider.presets import TRAIN_PRESETS, get_train_preset
from ttdp.systems.pusher_slider.reward import boundary_penalty
from ttdp.systems.pusher_slider.task import make_problem


def _batch(n: int = 64, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    s = torch.rand(n, 6, generator=g, dtype=torch.float64)
    s[:, :2] = s[:, :2] - 0.5
    s[:, 2] = (s[:, 2] - 0.5) * 6.0
    s[:, 3] = -0.1 + 0.035 * s[:, 3]
    s[:, 4] = (s[:, 4] - 0.5) * 0.12
    s[:, 5] = torch.randint(0, 4, (n,), generator=g).double()
    a = torch.rand(n, 3, generator=g, dtype=torch.float64)
    a[:, 0] *= 0.1
    a[:, 1] = (a[:, 1] - 0.5) * 0.2
    a[:, 2] = torch.randint(0, 4, (n,), generator=g).double()
    return s, a


def test_problem_wraps_the_pure_functions() -> None:
    prob = make_problem(ps.TINY_GRID, ps.PAPER)
    assert isinstance(prob, Problem) and prob.gamma == 0.99 and prob.dt == ps.PAPER.dt
    s, a = _batch()
    torch.testing.assert_close(prob.step(s, a), ps.step(s, a, ps.PAPER), rtol=0, atol=0)
    torch.testing.assert_close(prob.reward(s, a), ps.reward(s, a, ps.PAPER), rtol=0, atol=0)
    far = s.clone()
    far[:, 0] = 0.9
    assert float(prob.project(far)[:, 0].max()) == 0.5


def test_problem_rejects_wrong_types() -> None:
    with pytest.raises(TypeError, match="grids"):
        make_problem(ps.TINY_GRID.state, ps.PAPER)
    with pytest.raises(TypeError, match="params"):
        make_problem(ps.TINY_GRID, "paper")


def test_presets_are_named_and_consistent() -> None:
    assert set(TRAIN_PRESETS) == {"tiny", "quick", "paper", "quick_mujoco_fit", "quick_mujoco_f"}
    paper = get_train_preset("paper")
    assert paper.grids.state.shape == (201, 201, 200, 8, 200, 4)
    assert paper.grids.action.shape == (50, 50, 4)
    assert paper.solver.value.eps == paper.solver.advantage.eps == 1e-3 and paper.gamma == 0.99
    with pytest.raises(ValueError, match="preset"):
        get_train_preset("huge")


def test_boundary_penalty_closed_form() -> None:
    s = torch.zeros(4, 6, dtype=torch.float64)
    s[:, 0] = torch.tensor([0.0, 0.45, -0.5, 0.3])
    s[:, 1] = torch.tensor([0.0, 0.0, 0.45, -0.41])
    # Band of width 0.1 inside [-0.5, 0.5]: depth relu(|x| - 0.4) / 0.1, squared, summed.
    want = torch.tensor([0.0, 0.25, 1.0 + 0.25, 0.01], dtype=torch.float64)
    torch.testing.assert_close(boundary_penalty(s, ps.PAPER, 0.1), want)


def test_boundary_weight_only_changes_reward_near_edges() -> None:
    s, a = _batch(256)
    cfg = ps.RewardConfig(boundary_weight=2.0, boundary_margin=0.1)
    r0 = ps.reward(s, a, ps.PAPER)
    r1 = ps.reward(s, a, ps.PAPER, cfg)
    inner = (s[:, :2].abs() <= 0.4).all(dim=1)
    torch.testing.assert_close(r1[inner], r0[inner])
    assert bool((r1[~inner] < r0[~inner]).all())
    torch.testing.assert_close(r0 - r1, 2.0 * boundary_penalty(s, ps.PAPER, 0.1))
    with pytest.raises(ValueError, match="boundary_margin"):
        ps.RewardConfig(boundary_margin=0.0)


def test_block_nodes_grading_and_errors() -> None:
    from ttdp.systems.pusher_slider.grids import block_nodes

    uni = block_nodes(-0.5, 0.5, 11)
    assert uni == pytest.approx(tuple(-0.5 + 0.1 * k for k in range(11)))
    x = torch.tensor(block_nodes(-0.62, 0.62, 63, 3.0), dtype=torch.float64)
    h = x[1:] - x[:-1]
    assert float(x[31]) == 0.0 and float(x[0]) == -0.62 and float(x[-1]) == 0.62
    # spacing at the centre is stretch / sinh(stretch) times the uniform one
    assert float(h[31]) == pytest.approx(1.24 / 62 * 3 / math.sinh(3), rel=5e-3)
    assert bool((h[32:] >= h[31:-1]).all())  # grows toward the edge
    for bad in [dict(lo=-0.5, hi=0.4, n=5), dict(lo=-0.5, hi=0.5, n=1),
                dict(lo=-0.5, hi=0.5, n=5, stretch=-1.0)]:
        with pytest.raises(ValueError):
            block_nodes(**bad)


def test_exits_and_admissible_actions() -> None:
    prob = make_problem(ps.TINY_GRID, ps.PAPER)
    s = torch.tensor([[0.4995, 0.0, 0.0, ps.PAPER.x_touch, 0.0, 0.0],
                      [0.0, 0.0, 0.0, ps.PAPER.x_touch, 0.0, 0.0]], dtype=torch.float64)
    push = torch.tensor([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], dtype=torch.float64)
    # pushing face 0 moves the block along +x: 2.5 mm, out of the domain from 0.4995 only
    assert prob.admissible(s, push).tolist() == [False, True]
    idle = torch.zeros(2, 3, dtype=torch.float64)
    assert prob.admissible(s, idle).tolist() == [True, True]
    from ttdp.systems.pusher_slider.task import exits

    out = torch.tensor([[0.5001, 0, 0, -0.08, 0, 0], [0, -0.5, 0, -0.08, 0, 0]],
                       dtype=torch.float64)
    assert exits(out, ps.PAPER).tolist() == [True, False]


def test_bad_exits_and_margin_are_refused() -> None:
    from ttdp.dp import ProblemError

    base = make_problem(ps.TINY_GRID, ps.PAPER)
    with pytest.raises(ProblemError, match="exits"):
        Problem(base.name, base.state_grid, base.action_grid, base.step, base.reward,
                base.gamma, base.dt, exits=3)
    wrong = Problem(base.name, base.state_grid, base.action_grid, base.step, base.reward,
                    base.gamma, base.dt, exits=lambda s: s[:, 0] > 0.5)
    s = torch.zeros(2, 6, dtype=torch.float64)
    a = torch.zeros(2, 3, dtype=torch.float64)
    assert wrong.admissible(s, a).tolist() == [True, True]
    bad = Problem(base.name, base.state_grid, base.action_grid, base.step, base.reward,
                  base.gamma, base.dt, exits=lambda s: s[:, 0])
    with pytest.raises(ProblemError, match="exits must return"):
        bad.admissible(s, a)
    with pytest.raises(ValueError, match="block_margin"):
        ps.make_grids("x", n_block=5, n_theta=4, n_px=2, n_py=3, n_vn=2, n_vt=3,
                      block_margin=-0.1)


def test_train_refuses_a_preset_with_mujoco_as_f(tmp_path):
    """`ttdp train` builds the quasi-static problem; a preset whose forward model is MuJoCo
    must not silently train on it."""
    from ttdp.runs import RunError, train
    from ttdp.systems.pusher_slider.presets import TRAIN_PRESETS

    with pytest.raises(RunError, match="ttdp.mujoco_train"):
        train(tmp_path / "run", TRAIN_PRESETS["quick_mujoco_f"])
    assert not (tmp_path / "run").exists()
