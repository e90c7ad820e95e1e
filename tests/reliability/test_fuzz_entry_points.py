"""Property-based fuzz of library entry points: grids, loaders, policies and episode lengths
either give the right answer or raise a named ``ValueError`` / ``TypeError`` (never another
exception, never a silently snapped or NaN result)."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ttdp.dp import Solution
from ttdp.dp.checkpoint import CheckpointError
from ttdp.runs import load_policy
from ttdp.systems.pusher_slider import PAPER
from ttdp.systems.pusher_slider.rollout import MAX_EPISODE_SECONDS, episode_steps
from ttdp.tt import Axis
from ttdp.tt import io as ttio

FAST = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
finite = st.floats(-1e3, 1e3, allow_nan=False)
any_float = st.one_of(finite, st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0]))


@FAST
@given(nodes=st.lists(st.integers(-5, 5), min_size=1, max_size=6, unique=True),
       values=st.lists(st.one_of(st.integers(-6, 6).map(float), any_float), min_size=1,
                       max_size=8),
       mode=st.sampled_from(["clamp", "raise"]))
def test_discrete_lookup_is_exact_or_raises(nodes, values, mode):
    ax = Axis.discrete(nodes, name="d")
    x = torch.tensor(values, dtype=torch.float64)
    try:
        i0, i1, w = ax.locate(x, mode)
    except ValueError as e:
        assert "axis 'd'" in str(e) and "not one of" in str(e)
        assert any(v not in nodes for v in values)
        return
    assert all(v in nodes for v in values)
    assert [nodes[i] for i in i0.tolist()] == values and torch.equal(i0, i1)
    assert float(w.abs().sum()) == 0.0


@FAST
@given(lo=finite, width=st.floats(1e-3, 1e3), n=st.integers(2, 9), periodic=st.booleans(),
       values=st.lists(any_float, min_size=1, max_size=8))
def test_continuous_locate_weights_are_valid_or_raise(lo, width, n, periodic, values):
    ax = Axis.uniform(lo, lo + width, n, name="c", periodic=periodic)
    x = torch.tensor(values, dtype=torch.float64)
    try:
        i0, i1, w = ax.locate(x, "clamp")
    except ValueError as e:
        assert "axis 'c'" in str(e) or "NaN" in str(e) or "finite" in str(e)
        assert not all(math.isfinite(v) for v in values) if periodic else any(
            math.isnan(v) for v in values)
        return
    assert bool(((w >= 0) & (w <= 1)).all()) and bool(torch.isfinite(w).all())
    assert bool(((i0 >= 0) & (i0 < n) & (i1 >= 0) & (i1 < n)).all())


@settings(max_examples=40, deadline=None, derandomize=True)
@given(blob=st.binary(max_size=600))
def test_garbage_files_are_one_line_errors(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("blob") / "x.pt"
    path.write_bytes(blob)
    with pytest.raises(CheckpointError) as e:
        Solution.load(path)
    assert "\n" not in str(e.value)
    with pytest.raises(ttio.TTFileError) as e2:
        ttio.load(path)
    assert "\n" not in str(e2.value)


@FAST
@given(seconds=st.one_of(any_float, st.floats(1e3, 1e15), st.integers(-10, 10**6)))
def test_episode_steps_is_bounded(seconds):
    try:
        k = episode_steps(PAPER, seconds)
    except (ValueError, TypeError) as e:
        assert "seconds" in str(e)
        assert not (math.isfinite(seconds) and 0 < seconds <= MAX_EPISODE_SECONDS)
        return
    assert 0 < seconds <= MAX_EPISODE_SECONDS and k == round(seconds / PAPER.dt)


@pytest.fixture(scope="module")
def policy(tiny_run):
    return load_policy(tiny_run)[0]


@FAST
@given(shape=st.lists(st.integers(0, 7), min_size=0, max_size=3),
       dtype=st.sampled_from([torch.float64, torch.float32, torch.int64, torch.bool]),
       fill=any_float)
def test_policy_act_shapes_and_dtypes(policy, shape, dtype, fill):
    x = torch.full(shape, fill, dtype=torch.float64).to(dtype) if shape else torch.tensor(fill)
    x = x.to(dtype)
    good_shape = (len(shape) == 2 and shape[1] == 6) or (len(shape) == 1 and shape[0] == 6)
    try:
        a = policy.act(x)
    except (ValueError, TypeError) as e:
        assert "states" in str(e)
        return
    # accepted: a float batch of 6-vectors, finite, with face `fill` on the face axis
    assert good_shape and dtype.is_floating_point and math.isfinite(fill)
    assert fill in (0.0, 1.0, 2.0, 3.0) or x.numel() == 0
    assert bool(torch.isfinite(a).all()) and a.shape[-1] == 3
