"""Problem validation (named errors for bad shapes, dtypes and non-finite values), TT order and
fingerprints."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from ttdp.dp import NonFiniteError, Problem, ProblemError
from ttdp.tt import Axis, Grid

SG = Grid.of(Axis.uniform(-1, 1, 5, name="x"), Axis.uniform(-2, 2, 4, name="v"),
             Axis.uniform(-math.pi, math.pi, 6, name="th", periodic=True))
AG = Grid.of(Axis.uniform(-1, 1, 3, name="u"), Axis.discrete((0, 1), name="mode"))


def good_step(s, a):
    return s + 0.1 * torch.stack([a[:, 0], a[:, 1], a[:, 0] * a[:, 1]], 1)


def good_reward(s, a):
    return -(s**2).sum(1) - a[:, 0] ** 2


def make(**kw):
    args = dict(name="toy", state_grid=SG, action_grid=AG, step=good_step, reward=good_reward,
                gamma=0.9, dt=0.1)
    args.update(kw)
    return Problem(**args)


def test_good_problem_sizes():
    p = make()
    assert (p.n_state, p.n_action) == (3, 2)
    assert p.tt_joint_grid.shape == (5, 4, 6, 3, 2)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(step=lambda s, a: s[:, :2]), "step.*must return shape"),
        (dict(step=lambda s, a: s.float()), "dtype"),
        (dict(reward=lambda s, a: good_reward(s, a)[:, None]), "reward.*must return shape"),
        (dict(reward=lambda s, a: (s[:, 0] > 0)), "floating"),
        (dict(reward=lambda s, a: good_reward(s, a).float()), "dtype"),
        (dict(step=lambda s, a: s @ torch.ones(2, 2)), "step failed"),
        (dict(gamma=1.0), "gamma"),
        (dict(gamma="x"), "gamma"),
        (dict(dt=0.0), "dt"),
        (dict(dt=float("nan")), "dt"),
        (dict(state_grid="grid"), "state_grid"),
        (dict(reward=3), "reward"),
        (dict(state_order=(0, 0, 1)), "state_order"),
        (dict(action_order=(0,)), "action_order"),
        (dict(name=""), "name"),
        (dict(project=lambda s: s[:, :1]), "project must return shape"),
    ],
)
def test_bad_problems_raise_problem_error(kw, match):
    with pytest.raises(ProblemError, match=match):
        make(**kw)


def test_nan_reward_names_the_state():
    def reward(s, a):
        r = good_reward(s, a)
        return torch.where(s[:, 0] > 0, torch.nan, r)

    with pytest.raises(NonFiniteError, match="reward is nan at state"):
        make(reward=reward)


def test_inf_next_state_raises():
    with pytest.raises(NonFiniteError, match="next state"):
        make(step=lambda s, a: s / (s[:, :1] - s[:, :1]))


def test_order_round_trip_and_grids():
    p = make(state_order=(2, 0, 1), action_order=(1, 0))
    assert p.tt_state_grid.names == ("th", "x", "v")
    assert p.tt_action_grid.names == ("mode", "u")
    g = torch.Generator().manual_seed(0)
    s = torch.randn(7, 3, generator=g, dtype=torch.float64)
    a = torch.randn(7, 2, generator=g, dtype=torch.float64)
    st = p.states_to_tt(s)
    assert torch.equal(st[:, 0], s[:, 2]) and torch.equal(st[:, 1], s[:, 0])
    assert torch.equal(p.states_from_tt(st), s)
    assert torch.equal(p.actions_from_tt(p.actions_to_tt(a)), a)


def test_fingerprint_tracks_identity():
    p = make()
    assert p.fingerprint == make().fingerprint
    assert p.fingerprint != make(gamma=0.95).fingerprint
    assert p.fingerprint != make(name="other").fingerprint
    assert p.fingerprint != p.with_order(state_order=(1, 0, 2)).fingerprint
    sg2 = Grid.of(*SG.axes[:2], Axis.uniform(-math.pi, math.pi, 7, name="th", periodic=True))
    assert p.fingerprint != make(state_grid=sg2).fingerprint
    assert p.fingerprint != make(params=(1, 2)).fingerprint


def test_checked_calls_catch_late_nan():
    # Finite on the probe batch, NaN at a state the probe never sees.
    def reward(s, a):
        return torch.where(s[:, 1] > 10, torch.nan, good_reward(s, a))

    p = make(reward=reward)
    s = torch.tensor([[0.0, 11.0, 0.0]], dtype=torch.float64)
    a = torch.zeros(1, 2, dtype=torch.float64)
    with pytest.raises(NonFiniteError):
        p.checked_reward(s, a)


def test_keep_replaces_exits_in_admissible_and_is_checked():
    """``keep`` sees the current and the next state; a wrong return is named."""
    from ttdp.systems import point_mass

    base = point_mass.make_problem("tiny")
    s = torch.tensor([[0.0, 0.0], [0.5, 0.5]], dtype=torch.float64)
    a = torch.zeros(2, base.n_action, dtype=torch.float64)
    calls = []

    def keep(states, nxt):
        calls.append((states.clone(), nxt.clone()))
        return states[:, 0] < 0.25

    prob = dataclasses.replace(base, keep=keep, validate=False)
    assert prob.admissible(s, a).tolist() == [True, False]
    assert torch.equal(calls[0][0], s) and torch.equal(calls[0][1], prob.step(s, a))
    assert prob.with_order(tuple(reversed(range(base.n_state)))).admissible(s, a).tolist() == [
        True, False]
    assert prob.fingerprint == base.fingerprint
    bad = dataclasses.replace(base, keep=lambda st, nx: st[:, 0], validate=False)
    with pytest.raises(ProblemError, match="keep must return"):
        bad.admissible(s, a)
    with pytest.raises(ProblemError, match="keep"):
        dataclasses.replace(base, keep=3)
