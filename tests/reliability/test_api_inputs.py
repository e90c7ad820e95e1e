"""Public entry points reject states and actions whose discrete coordinates are not on the grid
(issue 15, item 1), property-based over values on and off the discrete axes."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ttdp.dp import Solution
from ttdp.runs import load_policy
from ttdp.systems.pusher_slider import PAPER, step
from ttdp.tt import Axis, Grid, eval_points
from ttdp.tt.create import zeros

FACES = (0.0, 1.0, 2.0, 3.0)
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])
off_face = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False).filter(lambda v: min(abs(v - f) for f in FACES) > 1e-3),
    st.sampled_from([4.0, -1.0, 1.5, 100.0, 0.5, 3.0001, -0.001]),
)


@pytest.fixture(scope="module")
def policy(tiny_run):
    return load_policy(tiny_run)[0]


def _state(face: float, n: int = 3) -> torch.Tensor:
    x = torch.tensor([[0.1, -0.05, 0.3, -0.08, 0.0, 0.0]], dtype=torch.float64).repeat(n, 1)
    x[-1, 5] = face  # the bad row last: the message must name it
    return x


@SETTINGS
@given(face=off_face)
def test_act_rejects_faces_off_the_axis(policy, face):
    with pytest.raises(ValueError, match=r"argument 'states', column 5 .*at row 2 is not one of"):
        policy.act(_state(face))
    # pusher_slider.step rejects the same states: both entry points agree
    u = torch.zeros(3, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match="face"):
        step(_state(face), u, PAPER)


@SETTINGS
@given(face=off_face)
def test_value_and_advantage_reject_faces_off_the_axis(policy, face):
    sol: Solution = policy.solution
    with pytest.raises(ValueError, match=r"argument 'states', column 5"):
        sol.value(_state(face))
    acts = torch.tensor([[0.02, 0.0, 0.0]] * 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"argument 'states', column 5"):
        policy.advantage(_state(face), acts)
    acts[1, 2] = face
    with pytest.raises(ValueError, match=r"argument 'actions', column 2 .*at row 1"):
        policy.advantage(_state(0.0), acts)


@SETTINGS
@given(face=st.sampled_from(FACES), single=st.booleans())
def test_faces_on_the_axis_are_accepted_and_distinct(policy, face, single):
    x = _state(face, 1)
    a = policy.act(x[0] if single else x)
    assert a.shape == ((3,) if single else (1, 3)) and bool(torch.isfinite(a).all())
    assert float(a.reshape(-1, 3)[0, 2]) in FACES
    assert torch.isfinite(policy.solution.value(x)).all()


def test_act_of_face_4_is_not_the_act_of_face_3(policy):
    # the reported symptom: act(face=4) used to equal act(face=3)
    assert policy.act(_state(3.0, 1)).shape == (1, 3)
    with pytest.raises(ValueError):
        policy.act(_state(4.0, 1))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_act_rejects_non_finite(policy, bad):
    x = _state(0.0)
    x[0, 1] = bad
    with pytest.raises(ValueError, match="states"):
        policy.act(x)


@pytest.mark.parametrize("mode", ["clamp", "raise"])
def test_eval_points_never_snaps_discrete_values(mode):
    g = Grid.of(Axis.uniform(0.0, 1.0, 5, name="x"), Axis.discrete([0, 1, 2, 3], name="face"))
    tt = zeros(g)
    ok = torch.tensor([[0.3, 2.0], [1.5, 0.0]], dtype=torch.float64)
    if mode == "clamp":
        assert eval_points(tt, ok, out_of_range=mode).shape == (2,)
    for face in (4.0, -1.0, 1.5, 2.0 + 1e-3):
        pts = torch.tensor([[0.3, 2.0], [0.5, face]], dtype=torch.float64)
        with pytest.raises(ValueError, match=r"argument 'points', column 1 \(axis 'face'\)"):
            eval_points(tt, pts, out_of_range=mode)


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(0, 200), max_batch=st.integers(1, 64))
def test_act_chunked_equals_unchunked(policy, n, max_batch):
    from ttdp.dp import Policy

    g = torch.Generator().manual_seed(n)
    x = _state(0.0, max(n, 1))[:n].clone()
    x[:, :2] += 0.2 * (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5)
    x[:, 5] = torch.randint(0, 4, (n,), generator=g).double()
    chunked = Policy(policy.solution, project=policy.project, max_batch=max_batch)
    assert torch.equal(chunked.act(x), policy.act(x))
    v = policy.solution.V
    xt = x[:, list(policy.solution.state_order)]
    # equal up to summation order (BLAS blocks differ with the batch shape)
    torch.testing.assert_close(eval_points(v, xt, max_batch=max_batch), eval_points(v, xt),
                               rtol=1e-12, atol=1e-15)
