"""Axes and grids: index <-> value maps, interpolation weights, periodic wrap, validation."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import Axis, Grid

DTYPES = [torch.float64, torch.float32]
TOL = {torch.float64: 1e-12, torch.float32: 1e-5}


def brute_locate(nodes: list[float], x: float) -> tuple[int, int, float]:
    """Reference: scan for the interval holding x (x inside [nodes[0], nodes[-1]])."""
    for i in range(len(nodes) - 1):
        if nodes[i] <= x <= nodes[i + 1]:
            return i, i + 1, (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    raise AssertionError("x outside the nodes")


def test_uniform_axis_nodes_and_values():
    a = Axis.uniform(-1.0, 2.0, 4, name="x")
    assert a.n == 4 and a.lo == -1.0 and a.hi == 2.0 and a.is_uniform and not a.periodic
    assert a.nodes == (-1.0, 0.0, 1.0, 2.0)
    idx = torch.tensor([3, 0, 2])
    torch.testing.assert_close(a.values(idx), torch.tensor([2.0, -1.0, 1.0], dtype=torch.float64))
    assert a.values(idx, dtype=torch.float32).dtype == torch.float32
    p = Axis.uniform(-math.pi, math.pi, 8, name="th", periodic=True)
    assert p.periodic and p.period == pytest.approx(2 * math.pi) and p.hi == pytest.approx(math.pi)
    assert p.nodes[-1] == pytest.approx(math.pi - 2 * math.pi / 8) and p.is_uniform


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize(
    "axis",
    [Axis.uniform(-2.0, 3.0, 6, name="u"), Axis.from_nodes([0.0, 0.1, 0.5, 0.55, 2.0], name="nu")],
    ids=["uniform", "nonuniform"],
)
def test_locate_matches_brute_force(axis, dtype):
    g = torch.Generator().manual_seed(0)
    x = axis.lo + (axis.hi - axis.lo) * torch.rand(200, generator=g, dtype=torch.float64)
    x = torch.cat([x, torch.tensor(axis.nodes, dtype=torch.float64)]).to(dtype)
    i0, i1, w = axis.locate(x)
    assert i0.dtype == torch.long and w.dtype == dtype
    assert bool(((w >= 0) & (w <= 1)).all()) and torch.equal(i1, i0 + 1)
    nodes = axis.node_tensor(dtype=torch.float64)
    # Linear functions are reproduced exactly: x = (1-w) x_i0 + w x_i1.
    torch.testing.assert_close((1 - w.double()) * nodes[i0] + w.double() * nodes[i1], x.double(),
                               atol=10 * TOL[dtype], rtol=0)
    for xv, a0, wv in zip(x.tolist()[:50], i0.tolist(), w.tolist(), strict=False):
        r0, _, rw = brute_locate(list(axis.nodes), xv)
        # At a node the interval on either side is fine; compare the located point instead.
        pos = axis.nodes[a0] + wv * (axis.nodes[a0 + 1] - axis.nodes[a0])
        assert pos == pytest.approx(axis.nodes[r0] + rw * (axis.nodes[r0 + 1] - axis.nodes[r0]),
                                    abs=10 * TOL[dtype])


def test_clamp_vs_raise():
    a = Axis.uniform(0.0, 1.0, 5, name="speed")
    x = torch.tensor([-0.5, 1.7, 0.3], dtype=torch.float64)
    i0, i1, w = a.locate(x, "clamp")
    assert (i0.tolist(), i1.tolist()) == ([0, 3, 1], [1, 4, 2])
    torch.testing.assert_close(w[:2], torch.tensor([0.0, 1.0], dtype=torch.float64))
    with pytest.raises(ValueError, match="speed.*outside"):
        a.locate(x, "raise")
    a.locate(torch.tensor([0.0, 1.0], dtype=torch.float64), "raise")  # ends are inside
    with pytest.raises(ValueError, match="out_of_range"):
        a.locate(x, "wrap")
    with pytest.raises(ValueError, match="out_of_range"):
        Axis.discrete([1, 2]).locate(x, "wrap")
    with pytest.raises(ValueError, match="out_of_range"):
        Axis.uniform(0.0, 1.0, 4, periodic=True).locate(x, "wrap")
    assert a.nearest_index(x).tolist() == [0, 4, 1]


@pytest.mark.parametrize("uniform", [True, False])
def test_periodic_wrap_across_last_node(uniform):
    if uniform:
        a = Axis.uniform(0.0, 4.0, 4, name="th", periodic=True)  # nodes 0,1,2,3, period 4
    else:
        a = Axis.from_nodes([0.0, 1.0, 1.5, 3.0], name="th", period=4.0)
    assert a.is_uniform == uniform
    x = torch.tensor([3.25, 3.75, -0.25, 7.25, -4.75, 4.0, 0.0], dtype=torch.float64)
    i0, i1, w = a.locate(x, "raise")  # periodic axes are never out of range
    assert i0.tolist()[:5] == [3, 3, 3, 3, 3] and i1.tolist()[:5] == [0, 0, 0, 0, 0]
    torch.testing.assert_close(w[:5], torch.tensor([0.25, 0.75, 0.75, 0.25, 0.25],
                                                   dtype=torch.float64))
    # 4.0 and 0.0 are the first node.
    for k in (5, 6):
        node = a.nodes[i0[k]] if w[k] < 0.5 else a.nodes[i1[k]]
        assert node == 0.0 and min(float(w[k]), 1 - float(w[k])) < 1e-12
    with pytest.raises(ValueError, match="th.*finite"):
        a.locate(torch.tensor([math.inf], dtype=torch.float64))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(x=st.floats(-50.0, 50.0))
def test_periodic_shift_invariance(x):
    a = Axis.from_nodes([-1.0, 0.0, 0.5, 2.0], name="p", period=4.0)
    t = torch.tensor([x, x + 4.0, x - 8.0], dtype=torch.float64)
    i0, i1, w = a.locate(t)
    f = torch.tensor([1.0, -2.0, 0.5, 3.0], dtype=torch.float64)  # a function on the nodes
    v = (1 - w) * f[i0] + w * f[i1]
    torch.testing.assert_close(v, v[:1].expand(3), atol=1e-9, rtol=0)


def test_discrete_exact_lookup():
    a = Axis.discrete([2.0, -1.0, 5.0], name="face")
    assert a.is_discrete and a.lo == -1.0 and a.hi == 5.0
    x = torch.tensor([5.0, 2.0, -1.0], dtype=torch.float64)
    i0, i1, w = a.locate(x, "raise")
    assert i0.tolist() == [2, 0, 1] and torch.equal(i0, i1) and float(w.abs().max()) == 0.0
    # A value that is not a choice is never snapped to the nearest one, in either mode.
    for mode in ("clamp", "raise"):
        with pytest.raises(ValueError, match="face.*4.0 is not one of"):
            a.locate(torch.tensor([4.0], dtype=torch.float64), mode)
        with pytest.raises(ValueError, match="face.*not one of"):
            a.nearest_index(torch.tensor([5.0, 4.5]), mode)
    assert a.nearest_index(torch.tensor([5.0 + 1e-9, -1.0])).tolist() == [2, 1]  # round-off ok


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Axis.uniform(0.0, 1.0, 1, name="ax"), "ax.*n >= 2"),
        (lambda: Axis.from_nodes([0.5], name="ax"), "ax.*n >= 2"),
        (lambda: Axis.from_nodes([0.0, 2.0, 1.0], name="ax"), "ax.*increasing"),
        (lambda: Axis.from_nodes([0.0, 1.0, 1.0], name="ax"), "ax.*increasing"),
        (lambda: Axis.uniform(math.nan, 1.0, 3, name="ax"), "ax.*lo"),
        (lambda: Axis.uniform(0.0, math.inf, 3, name="ax"), "ax.*hi"),
        (lambda: Axis.uniform(1.0, 0.0, 3, name="ax"), "ax.*lo < hi"),
        (lambda: Axis.from_nodes([0.0, math.nan], name="ax"), "ax.*finite"),
        (lambda: Axis.discrete([], name="ax"), "ax.*at least one"),
        (lambda: Axis.discrete([1, 1], name="ax"), "ax.*distinct"),
        (lambda: Axis.from_nodes([0.0, 1.0, 2.0], name="ax", period=1.5), "ax.*period"),
    ],
)
def test_invalid_axes_raise_naming_the_axis(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_grid_basics_and_serialization():
    g = Grid.of(
        Axis.uniform(-1.0, 1.0, 3, name="x"),
        Axis.uniform(-math.pi, math.pi, 4, name="th", periodic=True),
        Axis.discrete([0, 1], name="face"),
    )
    assert g.d == 3 and g.shape == (3, 4, 2) and g.names == ("x", "th", "face")
    assert g.discrete_mask == (False, False, True)
    assert g[1:].shape == (4, 2) and g[0].name == "x"
    assert (g[:1] + g[1:]) == g
    assert Grid.from_dict(g.to_dict()) == g
    idx = torch.tensor([[0, 0, 0], [2, 3, 1]])
    pts = g.values(idx)
    torch.testing.assert_close(pts, torch.tensor([[-1.0, -math.pi, 0.0], [1.0, math.pi / 2, 1.0]],
                                                 dtype=torch.float64))
    assert torch.equal(g.nearest_indices(pts), idx)
    i0, i1, w = g.locate(pts)
    assert i0.shape == (2, 3) and w.dtype == torch.float64
    r1 = g.random_indices(100, torch.Generator().manual_seed(3))
    r2 = g.random_indices(100, torch.Generator().manual_seed(3))
    assert torch.equal(r1, r2) and r1.shape == (100, 3)
    assert bool((r1 >= 0).all()) and bool((r1 < torch.tensor(g.shape)).all())
    assert Grid.of(Axis.uniform(0.0, 1.0, 3, name="a")) != Grid.of(Axis.uniform(0.0, 1.0, 3))


def test_grid_bad_inputs():
    g = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.uniform(0.0, 1.0, 3, name="y"))
    with pytest.raises(ValueError, match="points"):
        g.locate(torch.zeros(4, 3, dtype=torch.float64))
    with pytest.raises(TypeError, match="points"):
        g.locate(torch.zeros(4, 2, dtype=torch.long))
    with pytest.raises(ValueError, match="NaN"):
        g.locate(torch.tensor([[0.5, math.nan]], dtype=torch.float64))
    with pytest.raises(ValueError, match="indices"):
        g.values(torch.tensor([[0, 3]]))
    with pytest.raises(TypeError, match="indices"):
        g.values(torch.tensor([[0.0, 1.0]]))
    with pytest.raises(ValueError, match="at least one axis"):
        Grid(())
    with pytest.raises(TypeError, match="Axis"):
        Grid.of(Axis.uniform(0.0, 1.0, 3), "y")


def test_random_points_cover_the_extent_and_reject_bad_input():
    g = Grid.of(Axis.uniform(-1.0, 2.0, 5), Axis.discrete([0.0, 1.0, 3.0]),
                Axis.uniform(0.0, 1.0, 4, periodic=True))
    x = g.random_points(4000, torch.Generator().manual_seed(0))
    assert x.shape == (4000, 3) and x.dtype == torch.float64
    assert float(x[:, 0].min()) >= -1.0 and float(x[:, 0].max()) <= 2.0
    assert set(x[:, 1].tolist()) == {0.0, 1.0, 3.0}
    wide = g.random_points(4000, torch.Generator().manual_seed(0), beyond=1.0)
    assert float(wide[:, 0].min()) < -1.0 - 2.0 and float(wide[:, 0].max()) > 2.0 + 2.0
    assert float(wide[:, 0].min()) >= -4.0 and float(wide[:, 0].max()) <= 5.0
    again = g.random_points(4000, torch.Generator().manual_seed(0))
    assert torch.equal(x, again)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="'n'"):
            g.random_points(bad)
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="beyond"):
            g.random_points(3, beyond=bad)
