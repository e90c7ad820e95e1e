"""Smoothing a TT along axes: equals the filter applied to the dense tensor, keeps constants and
linear functions, removes the node-alternating mode, keeps ranks; bad input is named."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import Axis, Grid, from_dense, rand
from ttdp.tt.ops import full
from ttdp.tt.smooth import binomial_filter, smooth


def _grid(shape, periodic=(), discrete=()):
    axes = []
    for k, n in enumerate(shape):
        if k in discrete:
            axes.append(Axis.discrete(list(range(n)), name=f"d{k}"))
        else:
            axes.append(Axis.uniform(0.0, 1.0, n, name=f"x{k}", periodic=k in periodic))
    return Grid.of(*axes)


def _dense_filter(x: torch.Tensor, axis: int, periodic: bool) -> torch.Tensor:
    """Independent reference: the filter written out with shifts of the dense tensor."""
    x = x.movedim(axis, 0)
    out = 0.5 * x
    if periodic:
        out = out + 0.25 * x.roll(1, 0) + 0.25 * x.roll(-1, 0)
    else:
        out = out.clone()
        out[1:-1] += 0.25 * x[:-2] + 0.25 * x[2:]
        out[0], out[-1] = x[0], x[-1]
    return out.movedim(0, axis)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), axes=st.sets(st.integers(0, 2), min_size=1, max_size=3),
       periodic=st.sets(st.integers(0, 2), max_size=3))
def test_equals_dense_filter(seed, axes, periodic):
    gen = torch.Generator().manual_seed(seed)
    grid = _grid((5, 7, 6), periodic=periodic)
    tt = rand(grid.shape, 3, generator=gen).with_grid(grid)
    ref = full(tt)
    for k in sorted(axes):
        ref = _dense_filter(ref, k, k in periodic)
    out = smooth(tt, sorted(axes))
    assert out.ranks == tt.ranks
    torch.testing.assert_close(full(out), ref, rtol=1e-12, atol=1e-12)


def test_keeps_constants_and_linear_functions():
    grid = _grid((9, 11), periodic=(1,))
    i = torch.arange(9, dtype=torch.float64)
    dense = (2.0 + 0.3 * i).unsqueeze(1).expand(9, 11).clone()  # linear in a bounded axis
    tt = from_dense(dense).with_grid(grid)
    torch.testing.assert_close(full(smooth(tt, [0, 1])), dense, rtol=1e-12, atol=1e-12)


def test_removes_alternating_mode_and_damps_slow_waves_little():
    n = 40
    grid = _grid((n,), periodic=(0,))
    j = torch.arange(n, dtype=torch.float64)
    alt = torch.cos(math.pi * j)
    slow = torch.cos(2 * math.pi * j / 20)  # wavelength 20 nodes
    out_alt = full(smooth(from_dense(alt).with_grid(grid), [0]))
    out_slow = full(smooth(from_dense(slow).with_grid(grid), [0]))
    assert out_alt.abs().max() < 1e-12
    torch.testing.assert_close(out_slow, slow * math.cos(math.pi / 20) ** 2)


def test_passes_equal_repeated_filtering():
    f1 = binomial_filter(8, periodic=True)
    f3 = binomial_filter(8, periodic=True, passes=3)
    torch.testing.assert_close(f3, f1 @ f1 @ f1)
    assert torch.allclose(f3.sum(1), torch.ones(8, dtype=torch.float64))


def test_passes_per_axis():
    grid = _grid((5, 7, 6), periodic=(2,))
    tt = rand(grid.shape, 3, generator=torch.Generator().manual_seed(3)).with_grid(grid)
    twice = smooth(smooth(tt, [0, 2]), [2])
    torch.testing.assert_close(full(smooth(tt, {0: 1, 2: 2})), full(twice), rtol=1e-12,
                               atol=1e-12)
    torch.testing.assert_close(full(smooth(tt, [1], passes=2)), full(smooth(smooth(tt, [1]), [1])),
                               rtol=1e-12, atol=1e-12)


def test_dtype_follows_input():
    grid = _grid((5, 6))
    tt = rand(grid.shape, 2, generator=torch.Generator().manual_seed(0)).to(
        dtype=torch.float32).with_grid(grid)
    out = smooth(tt, [1])
    assert out.dtype == torch.float32


@pytest.mark.parametrize(
    "axes, match",
    [([3], "indices in"), ([0, 0], "distinct"), ([2], "discrete"), ([1], "< 3 nodes")],
)
def test_bad_axes_are_named(axes, match):
    grid = _grid((5, 2, 3), discrete=(2,))
    tt = rand(grid.shape, 2, generator=torch.Generator().manual_seed(0)).with_grid(grid)
    with pytest.raises(ValueError, match=match):
        smooth(tt, axes)


def test_needs_a_grid():
    tt = rand((4, 5), 2, generator=torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="with a grid"):
        smooth(tt, [0])
    with pytest.raises(ValueError, match="argument 'n'"):
        binomial_filter(2)
