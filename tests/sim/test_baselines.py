"""Hand-written baselines: the full-state feedback pushing controller (batched, valid,
deterministic, reaches the target) and the centre-push baseline's action bounds."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import torch

from ttdp.sim import CentrePushBaseline, FeedbackPushBaseline, initial_states, rollout
from ttdp.systems.pusher_slider import PAPER, step, wrap_angle

F64 = torch.float64
XT = -0.065


def _random_states(n: int, seed: int = 0) -> torch.Tensor:
    """States over the whole state domain: separated and touching pushers, every face."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, 5, generator=g, dtype=F64)
    lo = torch.tensor([-0.5, -0.5, -math.pi, -0.1, -0.06], dtype=F64)
    hi = torch.tensor([0.5, 0.5, math.pi, XT, 0.06], dtype=F64)
    x = lo + u * (hi - lo)
    x[: n // 2, 3] = XT  # half of them touching
    x[: n // 8, :2] *= 0.03  # some near the goal (rotate / place phases)
    face = torch.randint(0, 4, (n,), generator=g).to(F64)
    return torch.cat([x, face[:, None]], dim=1)


@pytest.mark.parametrize("cls", [FeedbackPushBaseline, CentrePushBaseline])
def test_actions_batched_valid_deterministic(cls):
    pol = cls(PAPER)
    x = _random_states(400)
    u = pol(x)
    assert u.shape == (400, 3) and u.dtype == F64
    assert float(u[:, 0].min()) >= 0.0 and float(u[:, 0].max()) <= 0.1
    assert float(u[:, 1].min()) >= -0.1 and float(u[:, 1].max()) <= 0.1
    assert set(u[:, 2].tolist()) <= {0.0, 1.0, 2.0, 3.0}
    assert torch.equal(u, pol(x.clone()))  # deterministic
    # no coupling between samples: each row alone gives the same action as in the batch
    for i in (0, 57, 199, 333, 399):
        torch.testing.assert_close(pol(x[i : i + 1])[0], u[i], rtol=0, atol=1e-15)
    # float32 in, float32 out
    assert pol(x.float()).dtype == torch.float32


def test_feedback_baseline_reaches_the_target_from_fixed_starts():
    # block poses in the central set's range, pusher separated on face 0 at p_y = 0.02
    poses = [(0.2, 0.15, 1.2), (-0.22, 0.1, -1.5), (0.05, -0.24, 2.5), (-0.15, -0.2, 0.3)]
    x0 = torch.tensor([[*q, -0.08, 0.02, 0.0] for q in poses], dtype=F64)
    res = rollout(FeedbackPushBaseline(PAPER), x0, PAPER, n_steps=480, record=True)
    assert res.left_domain.tolist() == [False] * 4
    assert res.metrics.strict_success.tolist() == [True] * 4
    err = res.metrics.errors
    assert float(err.position.max()) < 1e-3  # placed within 1 mm
    assert float(err.theta.abs().max()) <= 0.0101  # turned to theta_done
    # it stops there: the last 40 steps do not move the block
    assert torch.equal(res.states[-40, :, :3], res.states[-1, :, :3])
    # the primary set is reached well before the end (10 s here)
    assert float(res.metrics.entry_time.max()) < 10.0


def test_feedback_baseline_turns_the_block_nearly_in_place():
    # at the goal position, turned by 2.5 rad: the block turns back while staying near the goal
    x0 = torch.tensor([[0.0, 0.0, 2.5, XT, 0.0, 1.0], [0.01, -0.01, -2.0, XT, 0.0, 3.0]], dtype=F64)
    res = rollout(FeedbackPushBaseline(PAPER), x0, PAPER, n_steps=400, record=True)
    drift = torch.linalg.vector_norm(res.states[:, :, :2], dim=2).max(dim=0).values
    assert float(drift[0]) < 0.012 and float(drift[1]) < 0.02  # never far from the goal
    assert res.metrics.strict_success.tolist() == [True, True]
    # it turned the short way: |theta| never grew beyond its start
    th = wrap_angle(res.states[:, :, 2]).abs()
    assert float(th[:, 0].max()) <= 2.5 + 1e-9 and float(th[:, 1].max()) <= 2.0 + 1e-9


def test_feedback_baseline_place_phase_is_exact():
    # 6 mm short of the goal along +y_B, angle done, pusher centred on face 1 (pushes +y_B):
    # pure normal pushes (no turn) land on the goal, then the pusher stops
    x = torch.tensor([[0.0, -0.006, 0.005, XT, 0.0, 1.0]], dtype=F64)
    pol = FeedbackPushBaseline(PAPER)
    faces = []
    for _ in range(6):
        u = pol(x)
        faces.append(int(u[0, 2]))
        x = step(x, u, PAPER)
    assert faces == [1] * 6
    assert float(torch.linalg.vector_norm(x[0, :2])) < 5e-4
    assert float(x[0, 2]) == 0.005  # a centred push with v_t = 0 does not turn the block
    assert torch.equal(pol(x)[0, :2], torch.zeros(2, dtype=F64))


def test_feedback_baseline_keeps_edge_starts_inside():
    # starts within 0.3 mm of each edge and at the corners, every face, angles of all signs
    rows = []
    for sx, sy in ((0.4997, 0.1), (-0.4997, -0.3), (0.2, 0.4997), (-0.45, -0.4997),
                   (0.4997, 0.4997), (-0.4997, 0.4997)):
        for th in (-2.8, -0.9, 0.4, 2.2):
            for face in (0.0, 1.0, 2.0, 3.0):
                rows.append([sx, sy, th, -0.095, -0.013, face])
    # and start 589 of the full set, which steering alone pushed out of the domain
    rows.append(initial_states("full")[589].tolist())
    x0 = torch.tensor(rows, dtype=F64)
    res = rollout(FeedbackPushBaseline(PAPER), x0, PAPER, n_steps=120, record=False,
                  compute_reward=False)
    assert int(res.left_domain.sum()) == 0


def test_feedback_baseline_config_changes_behaviour():
    # the translate-first variant pushes 3 cm away at the face centre instead of turning first
    x = torch.tensor([[0.03, 0.0, 1.0, XT, 0.04, 0.0]], dtype=F64)
    a = FeedbackPushBaseline(PAPER)(x)
    b = replace(FeedbackPushBaseline(PAPER), translate_radius=0.02)(x)
    assert float(b[0, 0]) == 0.0 and float(b[0, 1]) < 0  # relocating toward p_y = 0 first
    # the turning push sticks on the face: p_y stays at +rotate_py after the step
    nxt = step(x, a, PAPER)
    assert float(a[0, 0]) > 0
    assert float(nxt[0, 4]) == pytest.approx(0.04, abs=1e-15)
    assert float(nxt[0, 2]) < 1.0  # turned clockwise toward 0
