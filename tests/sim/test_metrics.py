"""Evaluation protocol: success criteria (spec 9, case 29), domain exit (30), first-entry time,
initial-state sets, disturbance scenario and the baseline policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ttdp.sim import (
    AUTHORS_SUCCESS,
    INITIAL_SET_SEEDS,
    PRIMARY,
    STRICT,
    CentrePushBaseline,
    DisturbanceScenario,
    episode_steps,
    final_errors,
    in_tolerance,
    initial_states,
    paper_initial_state,
    rollout,
)
from ttdp.systems.pusher_slider import PAPER, project

XT = -0.065
F64 = torch.float64


def S(rows):
    return torch.tensor([[*r, XT, 0.0, 0.0] for r in rows], dtype=F64)


def const_policy(v_n, v_t, face):
    def policy(x):
        u = torch.tensor([v_n, v_t, float(face)], dtype=x.dtype, device=x.device)
        return u.expand(x.shape[0], 3).clone()

    return policy


# 29 -----------------------------------------------------------------------------------------
def test_success_criteria_examples():
    deg15 = math.radians(15)
    x = S(
        [
            (0.03, -0.03, deg15),  # on the primary boundary: success
            (0.031, 0.0, 0.0),  # x just outside
            (
                0.0,
                0.0,
                2 * math.pi - 0.1,
            ),  # wrapped angle -0.1: success (not for the authors' test)
            (0.012, 0.016, 0.1),  # strict boundary: ||p|| = 0.02, |theta| = 0.1
            (0.015, 0.015, 0.0),  # primary only (||p|| = 0.0212)
            (0.0, 0.0, -deg15 - 1e-9),
        ]
    )
    assert in_tolerance(x, PRIMARY).tolist() == [True, False, True, True, True, False]
    assert in_tolerance(x, STRICT).tolist() == [False, False, True, True, False, False]
    assert in_tolerance(x, AUTHORS_SUCCESS).tolist() == [True, False, False, True, True, False]
    e = final_errors(x)
    assert float(e.theta[2]) == pytest.approx(-0.1, abs=1e-12)
    assert float(e.position[3]) == pytest.approx(0.02, abs=1e-15)


# 30 -----------------------------------------------------------------------------------------
def test_leaving_the_domain_ends_the_episode():
    x0 = S([(0.4905, 0.0, 0.0), (0.0, 0.0, 0.0)])
    res = rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=10)
    # 0.4905 + 4 * 0.0025 = 0.5005 > 0.5: out at step 4, then frozen
    assert res.left_domain.tolist() == [True, False]
    assert res.exit_step.tolist() == [4, -1]
    assert float(res.final_states[0, 0]) == pytest.approx(0.5005, abs=1e-12)
    assert torch.equal(res.states[4:, 0], res.states[4, 0].expand(7, 6))
    assert res.modes[4:, 0].tolist() == [-1] * 6
    assert float(res.final_states[1, 0]) == pytest.approx(0.025, abs=1e-12)
    assert res.metrics.left_domain_rate == 0.5
    assert not bool(res.metrics.success[0])
    # the DP projection clamps instead
    assert float(project(res.final_states, PAPER)[0, 0]) == 0.5


def test_first_entry_time_and_success():
    # pushing toward the goal along +x from s_x = -0.101: inside |s_x| <= 0.03 from t = 29
    # (-0.101 + 0.0725 = -0.0285); the push stops once s_x >= 0, at 0.0015 after 41 steps
    def policy(x):
        u = torch.zeros(x.shape[0], 3, dtype=x.dtype)
        u[:, 0] = (x[:, 0] < -1e-9).to(x.dtype) * 0.1
        return u

    x0 = S([(-0.101, 0.0, 0.0), (0.0, 0.0, 0.0), (0.2, 0.0, 0.0)])
    res = rollout(policy, x0, PAPER, n_steps=60)
    assert res.entry_step.tolist() == [29, 0, -1]
    assert res.metrics.success.tolist() == [True, True, False]
    np.testing.assert_allclose(res.metrics.entry_time.numpy()[:2], [0.725, 0.0], atol=1e-12)
    assert math.isnan(float(res.metrics.entry_time[2]))
    assert res.metrics.success_rate == pytest.approx(2 / 3)
    assert res.metrics.strict_success_rate == pytest.approx(2 / 3)
    assert float(res.final_states[0, 0]) == pytest.approx(0.0015, abs=1e-12)
    assert res.metrics.position_error_median == pytest.approx(0.0015, abs=1e-12)
    assert res.metrics.entry_time_median == pytest.approx(0.3625, abs=1e-12)


def test_entry_time_resets_when_the_state_leaves_the_set():
    # from -0.034: in at step 2, out again from step 26 (> 0.03) after 30 pushes on face 0
    # (to 0.041); then face 2 pushes back: <= 0.03 again at step 35; stop after 40
    calls = []

    def policy(x):
        t = len(calls)
        calls.append(t)
        face = 0 if t < 30 else 2
        return torch.tensor([[0.1 if t < 40 else 0.0, 0.0, float(face)]], dtype=x.dtype)

    res = rollout(policy, S([(-0.034, 0.0, 0.0)]), PAPER, n_steps=50, record=False)
    assert res.states is None
    assert res.entry_step.tolist() == [35]
    assert res.switches.tolist() == [1]
    assert float(res.final_states[0, 0]) == pytest.approx(0.016, abs=1e-12)


def test_stop_on_success_and_returns():
    x0 = S([(-0.0505, 0.0, 0.0)])
    res = rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=30, stop_on_success=True)
    # enters at step 9 (-0.0505 + 0.0225 = -0.028) and is frozen there
    assert res.entry_step.tolist() == [9]
    assert float(res.final_states[0, 0]) == pytest.approx(-0.028, abs=1e-12)
    # returns: paper reward -|s_x| (1 + 0.001 * 0.1) summed over the 9 acting steps
    want = -sum(0.0505 - 0.0025 * t for t in range(9)) * 1.0001
    assert float(res.returns[0]) == pytest.approx(want, rel=1e-12)
    assert res.switches.tolist() == [0]


def test_initial_state_sets():
    for which in ("central", "full"):
        x = initial_states(which)
        assert x.shape == (1000, 6) and x.dtype == F64
        assert torch.equal(x, initial_states(which))  # fixed seed
        assert torch.equal(x[:10], initial_states(which, n=10))
        s_half = 0.25 if which == "central" else 0.5
        th_half = math.pi / 2 if which == "central" else math.pi
        assert float(x[:, :2].abs().max()) <= s_half
        assert float(x[:, :2].abs().max()) > 0.95 * s_half
        assert float(x[:, 2].min()) >= -th_half and float(x[:, 2].max()) <= th_half
        assert float(x[:, 2].abs().max()) > 0.95 * th_half
        assert float(x[:, 3].min()) >= -0.1 and float(x[:, 3].max()) <= XT
        assert float(x[:, 4].abs().max()) <= 0.03
        assert set(x[:, 5].tolist()) == {0.0, 1.0, 2.0, 3.0}
        counts = torch.bincount(x[:, 5].long(), minlength=4)
        assert int(counts.min()) > 200  # roughly uniform faces
    assert not torch.equal(initial_states("central", seed=1), initial_states("central"))
    assert INITIAL_SET_SEEDS["central"] != INITIAL_SET_SEEDS["full"]
    assert initial_states("full", n=5, dtype=torch.float32).dtype == torch.float32
    np.testing.assert_array_equal(paper_initial_state()[0].numpy(), [0.05, 0.16, 0, -0.08, 0, 0])
    assert episode_steps(PAPER) == 2000
    assert episode_steps(PAPER.replace(dt=0.01)) == 5000


def test_disturbance_scenario_trigger():
    # centre push on face 2 (toward -x) from s_x = 0.201: ||s|| <= 0.1005 first at step 41
    x0 = torch.tensor([[0.201, 0.0, 0.0, XT, 0.0, 2.0], [0.0, 0.3, 0.0, XT, 0.0, 2.0]], dtype=F64)
    res = rollout(
        const_policy(0.1, 0.0, 2), x0, PAPER, n_steps=100, disturbance=DisturbanceScenario()
    )
    # the second episode moves along -x from (0, 0.3): never halves -> t = 2 s = step 80
    assert res.disturbed_step.tolist() == [41, 80]
    s41 = res.states[41, 0]
    np.testing.assert_allclose(s41[:4].numpy(), [0.0985 + 0.1, 0.03, math.pi / 2, -0.1], atol=1e-12)
    # knocked off: a free approach of 14 steps (-0.1 + 14 * 0.0025 = -0.065), block still
    assert torch.equal(res.states[55, 0, :3], s41[:3])
    assert res.modes[41:55, 0].tolist() == [3] * 14
    assert int(res.modes[55, 0]) == 0
    # absolute variant: the block is moved to the pose q_dist
    res2 = rollout(
        const_policy(0.1, 0.0, 2),
        x0[:1],
        PAPER,
        n_steps=50,
        disturbance=DisturbanceScenario(absolute=True),
    )
    np.testing.assert_allclose(res2.states[41, 0, :3].numpy(), [0.1, 0.03, math.pi / 2], atol=1e-15)


def test_baseline_policy_reaches_positions():
    x0 = initial_states("central", n=40)
    pol = CentrePushBaseline(PAPER)
    u = pol(x0)
    assert u.shape == (40, 3)
    assert float(u[:, 0].min()) >= 0 and float(u[:, 0].max()) <= 0.1
    assert float(u[:, 1].abs().max()) <= 0.1
    res = rollout(pol, x0, PAPER, n_steps=300, record=False, compute_reward=False)
    # position control only: every block ends near the goal, orientation is left to chance
    assert res.metrics.left_domain_rate == 0.0
    assert res.metrics.position_error_p95 < 0.01
    assert 0.0 < res.metrics.success_rate < 1.0


def test_discounted_returns_with_frozen_tails():
    g = 0.99
    # stop_on_success: 9 acting steps, then the block idles at -0.028 for steps 9..29
    x0 = S([(-0.0505, 0.0, 0.0)])
    res = rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=30, stop_on_success=True,
                  discount=g)
    want = sum(-(0.0505 - 0.0025 * t) * 1.0001 * g**t for t in range(9))
    want += sum(-0.028 * g**t for t in range(9, 30))
    assert float(res.discounted_returns[0]) == pytest.approx(want, rel=1e-12)
    assert res.metrics.return_mean == pytest.approx(want, rel=1e-12)
    # a domain exit at step 4: the exit pose (0.5005) idles for steps 4..9; the episode that
    # stays inside runs all 10 steps; discount 1 gives the plain sums
    x0 = S([(0.4905, 0.0, 0.0), (0.0, 0.0, 0.0)])
    for disc in (g, 1.0):
        res = rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=10, discount=disc)
        out = sum(-(0.4905 + 0.0025 * t) * 1.0001 * disc**t for t in range(4))
        out += sum(-0.5005 * disc**t for t in range(4, 10))
        ins = sum(-(0.0025 * t) * 1.0001 * disc**t for t in range(10))
        np.testing.assert_allclose(res.discounted_returns.numpy(), [out, ins], rtol=1e-12)
    # the undiscounted returns keep their meaning (acting steps only)
    assert float(res.returns[0]) == pytest.approx(
        sum(-(0.4905 + 0.0025 * t) * 1.0001 for t in range(4)), rel=1e-12
    )
    with pytest.raises(ValueError, match="discount"):
        rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=2, discount=1.5)
    assert rollout(const_policy(0.1, 0.0, 0), x0, PAPER, n_steps=2,
                   compute_reward=False).discounted_returns is None


def test_metrics_report_switches_and_returns():
    # faces 0, 1, 1, 2, ... : the policy switches every other step for the first episode only
    def policy(x):
        t = len(calls)
        calls.append(t)
        f = torch.tensor([float((t // 2) % 4), 0.0], dtype=x.dtype)[: x.shape[0]]
        return torch.stack([torch.zeros_like(f), torch.zeros_like(f), f], dim=1)

    calls: list[int] = []
    x0 = S([(0.1, 0.0, 0.0), (0.0, 0.2, 0.0)])
    res = rollout(policy, x0, PAPER, n_steps=8, record=False)
    # episode 0: faces 0 0 1 1 2 2 3 3 from face 0 -> 3 switches; episode 1 stays on 0
    assert res.switches.tolist() == [3, 0]
    m = res.metrics
    assert m.switches_median == pytest.approx(1.5) and m.switches_mean == pytest.approx(1.5)
    assert torch.equal(m.switches, res.switches)
    assert m.return_median == pytest.approx(float(res.discounted_returns.mean()), rel=1e-12)
    d = m.as_dict()
    assert {"switches_median", "switches_mean", "return_median", "return_mean"} <= set(d)
    # summarize without the optional inputs (older callers): nan summaries, no arrays
    from ttdp.sim import summarize

    m0 = summarize(res.final_states, res.left_domain, res.entry_step, PAPER.dt)
    assert math.isnan(m0.switches_median) and math.isnan(m0.return_mean)
    assert m0.switches is None and m0.discounted_returns is None
    with pytest.raises(ValueError, match="switches"):
        summarize(res.final_states, res.left_domain, res.entry_step, PAPER.dt,
                  switches=torch.zeros(3, dtype=torch.long))
