"""TT values at indices and points against dense tensors and closed-form functions."""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.tt import Axis, Grid, eval_indices, eval_points, from_dense, full, point_slices, rand

DTYPES = [torch.float64, torch.float32]
TOL = {torch.float64: dict(rtol=1e-10, atol=1e-10), torch.float32: dict(rtol=1e-4, atol=1e-4)}


def multilinear(p: torch.Tensor) -> torch.Tensor:
    """A function that is affine in each coordinate separately (rank 2 in TT form)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return (1 + 2 * x) * (3 - y) * (0.5 + z) + x * y - 4 * z + 0.25


def grid_tensor(fn, grid: Grid, dtype=torch.float64) -> torch.Tensor:
    """Dense tensor of fn at all grid nodes, shape grid.shape."""
    axes = [a.node_tensor(dtype=torch.float64) for a in grid.axes]
    mesh = torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, grid.d)
    return fn(mesh).reshape(grid.shape).to(dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_eval_indices_matches_dense(dtype):
    tt = rand((4, 3, 5, 2), [2, 3, 2], generator=torch.Generator().manual_seed(0), dtype=dtype)
    dense = full(tt)
    g = torch.Generator().manual_seed(1)
    idx = torch.stack([torch.randint(0, n, (300,), generator=g) for n in tt.shape], dim=1)
    got = eval_indices(tt, idx)
    assert got.shape == (300,) and got.dtype == dtype
    torch.testing.assert_close(got, dense[tuple(idx.T)], **TOL[dtype])
    assert eval_indices(tt, idx[:0]).shape == (0,)


@pytest.mark.parametrize("dtype", DTYPES)
def test_eval_points_exact_for_multilinear(dtype):
    grid = Grid.of(
        Axis.uniform(-1.0, 1.0, 5, name="x"),
        Axis.from_nodes([0.0, 0.3, 1.1, 2.0], name="y"),
        Axis.uniform(0.0, 2.0, 3, name="z"),
    )
    tt = from_dense(grid_tensor(multilinear, grid, dtype), grid=grid,
                    eps=1e-12 if dtype == torch.float64 else 1e-6)
    g = torch.Generator().manual_seed(2)
    lo = torch.tensor([a.lo for a in grid.axes], dtype=torch.float64)
    hi = torch.tensor([a.hi for a in grid.axes], dtype=torch.float64)
    pts = lo + (hi - lo) * torch.rand(500, 3, generator=g, dtype=torch.float64)
    torch.testing.assert_close(eval_points(tt, pts.to(dtype)).double(), multilinear(pts),
                               **TOL[dtype])
    # Points of the other dtype are accepted too (located in the wider dtype).
    p32 = pts.float()
    torch.testing.assert_close(eval_points(tt, p32).double(), multilinear(p32.double()),
                               **TOL[torch.float32])


def test_eval_points_at_nodes_equals_indices():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 4), Axis.from_nodes([0.0, 0.5, 2.0]),
                   Axis.discrete([3.0, -1.0]))
    tt = rand(grid, 3, generator=torch.Generator().manual_seed(3))
    idx = grid.random_indices(50, torch.Generator().manual_seed(4))
    torch.testing.assert_close(eval_points(tt, grid.values(idx)), eval_indices(tt, idx))


def test_periodic_wrap_interpolation():
    grid = Grid.of(Axis.uniform(-math.pi, math.pi, 6, name="th", periodic=True))
    vals = torch.tensor([1.0, 2.0, -1.0, 0.5, 4.0, -3.0], dtype=torch.float64)
    tt = from_dense(vals, grid=grid)
    h = 2 * math.pi / 6
    last = grid.axes[0].nodes[-1]
    x = torch.tensor([[last + 0.25 * h], [last + 0.25 * h - 2 * math.pi],
                      [last + 0.25 * h + 4 * math.pi], [math.pi]], dtype=torch.float64)
    got = eval_points(tt, x)
    expected = 0.75 * vals[-1] + 0.25 * vals[0]
    torch.testing.assert_close(got[:3], expected.expand(3))
    torch.testing.assert_close(got[3], vals[0])  # pi is the first node -pi again


def test_discrete_axis_exact_and_mixed():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.discrete([10.0, 20.0, 5.0], name="m"))
    dense = torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]], dtype=torch.float64)
    tt = from_dense(dense, grid=grid)
    pts = torch.tensor([[0.25, 20.0], [1.0, 5.0], [0.0, 10.0]], dtype=torch.float64)
    expected = torch.tensor([0.5 * 2.0 + 0.5 * 5.0, 9.0, 1.0], dtype=torch.float64)
    torch.testing.assert_close(eval_points(tt, pts, out_of_range="raise"), expected)
    with pytest.raises(ValueError, match="'m'.*not one of"):
        eval_points(tt, torch.tensor([[0.5, 15.0]], dtype=torch.float64), out_of_range="raise")


def test_clamping_outside_and_raise():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.uniform(-1.0, 1.0, 3, name="y"))
    tt = from_dense(grid_tensor(lambda p: 1 + p[:, 0] + 2 * p[:, 1], grid), grid=grid)
    out = torch.tensor([[-3.0, 0.5], [2.0, -7.0], [0.5, 9.0]], dtype=torch.float64)
    inside = torch.tensor([[0.0, 0.5], [1.0, -1.0], [0.5, 1.0]], dtype=torch.float64)
    torch.testing.assert_close(eval_points(tt, out), eval_points(tt, inside))
    torch.testing.assert_close(eval_points(tt, inside), 1 + inside[:, 0] + 2 * inside[:, 1])
    with pytest.raises(ValueError, match="'x'.*outside"):
        eval_points(tt, out, out_of_range="raise")


@pytest.mark.parametrize("max_batch", [1, 7, 64])
def test_max_batch_chunking_same_result(max_batch):
    grid = Grid.of(*(Axis.uniform(0.0, 1.0, 4) for _ in range(4)))
    tt = rand(grid, 3, generator=torch.Generator().manual_seed(5))
    idx = grid.random_indices(100, torch.Generator().manual_seed(6))
    pts = torch.rand(100, 4, generator=torch.Generator().manual_seed(7), dtype=torch.float64)
    torch.testing.assert_close(eval_indices(tt, idx, max_batch=max_batch), eval_indices(tt, idx),
                               rtol=1e-14, atol=1e-14)
    torch.testing.assert_close(eval_points(tt, pts, max_batch=max_batch), eval_points(tt, pts),
                               rtol=1e-14, atol=1e-14)


def _dense_interp(dense: torch.Tensor, grid: Grid, pts: torch.Tensor) -> torch.Tensor:
    """Independent reference: sum over the 2^d cell corners of the dense tensor."""
    i0, i1, w = grid.locate(pts)
    out = torch.zeros(pts.shape[0], dtype=dense.dtype)
    for corner in range(2 ** grid.d):
        bits = [(corner >> k) & 1 for k in range(grid.d)]
        idx = tuple(torch.where(torch.tensor(b, dtype=torch.bool), i1[:, k], i0[:, k])
                    for k, b in enumerate(bits))
        weight = torch.ones(pts.shape[0], dtype=dense.dtype)
        for k, b in enumerate(bits):
            weight = weight * (w[:, k] if b else 1 - w[:, k])
        out += weight * dense[idx]
    return out


@pytest.mark.parametrize("dtype", DTYPES)
def test_eval_points_both_contraction_paths_match_dense(dtype):
    # Axis sizes on both sides of the GEMM / gather switch, a periodic and a discrete axis,
    # ranks up to 7, and more points than one chunk.
    grid = Grid.of(
        Axis.uniform(0.0, 1.0, 70, name="x"),
        Axis.uniform(-math.pi, math.pi, 9, name="th", periodic=True),
        Axis.discrete([0.0, 1.0, 2.0], name="f"),
        Axis.uniform(0.0, 2.0, 120, name="y"),
        Axis.uniform(0.0, 1.0, 5, name="z"),
    )
    g = torch.Generator().manual_seed(11)
    tt = rand(grid, [5, 7, 6, 4], generator=g, dtype=dtype)
    n = 3000
    u = torch.rand(n, 5, generator=g, dtype=torch.float64)
    pts = torch.stack([u[:, 0], (u[:, 1] - 0.5) * 8, (u[:, 2] * 3).floor().clamp(max=2),
                       2 * u[:, 3], u[:, 4]], dim=1)
    expected = _dense_interp(full(tt).double(), grid, pts)
    for max_batch in (n, 100, 20):  # 20: below the sparse-product threshold
        torch.testing.assert_close(eval_points(tt, pts.to(dtype), max_batch=max_batch).double(),
                                   expected, **TOL[dtype])
    idx = grid.random_indices(n, g)
    torch.testing.assert_close(eval_indices(tt, idx), full(tt)[tuple(idx.T)], **TOL[dtype])


def test_point_slices_interpolate_core():
    core = torch.randn(2, 5, 3, generator=torch.Generator().manual_seed(8), dtype=torch.float64)
    i0, i1 = torch.tensor([0, 3]), torch.tensor([1, 4])
    w = torch.tensor([0.25, 1.0], dtype=torch.float64)
    s = point_slices(core, i0, i1, w)
    assert s.shape == (2, 2, 3)
    torch.testing.assert_close(s[0], 0.75 * core[:, 0] + 0.25 * core[:, 1])
    torch.testing.assert_close(s[1], core[:, 4])


def test_bad_shapes_and_inputs_raise():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3), Axis.uniform(0.0, 1.0, 4))
    tt = rand(grid, 2)
    with pytest.raises(ValueError, match="indices"):
        eval_indices(tt, torch.zeros(5, 3, dtype=torch.long))
    with pytest.raises(ValueError, match="indices"):
        eval_indices(tt, torch.zeros(5, dtype=torch.long))
    with pytest.raises(TypeError, match="indices"):
        eval_indices(tt, torch.zeros(5, 2))
    with pytest.raises(ValueError, match="indices"):
        eval_indices(tt, torch.tensor([[0, 4]]))
    with pytest.raises(ValueError, match="indices"):
        eval_indices(tt, torch.tensor([[-1, 0]]))
    with pytest.raises(ValueError, match="max_batch"):
        eval_indices(tt, torch.zeros(5, 2, dtype=torch.long), max_batch=0)
    with pytest.raises(ValueError, match="points"):
        eval_points(tt, torch.zeros(5, 3, dtype=torch.float64))
    with pytest.raises(TypeError, match="points"):
        eval_points(tt, torch.zeros(5, 2, dtype=torch.long))
    with pytest.raises(ValueError, match="grid"):
        eval_points(tt.with_grid(None), torch.zeros(5, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="grid"):
        eval_points(tt, torch.zeros(5, 2, dtype=torch.float64), grid=Grid.of(Axis.uniform(0, 1, 3)))
    with pytest.raises(ValueError, match="NaN"):
        eval_points(tt, torch.tensor([[math.nan, 0.0]], dtype=torch.float64))
    # Explicit grid for a TT without one.
    plain = tt.with_grid(None)
    pts = torch.rand(10, 2, generator=torch.Generator().manual_seed(9), dtype=torch.float64)
    torch.testing.assert_close(eval_points(plain, pts, grid=grid), eval_points(tt, pts))


def test_float32_points_on_float64_tt_keep_float64_weights():
    # On a fine grid, float32 weights would be off by ~1e-7 * x / h = ~1e-3 of a cell.
    axis = Axis.uniform(0.0, 1.0, 30001, name="x")
    tt = from_dense(axis.node_tensor(), grid=Grid.of(axis))  # f(x) = x
    p32 = torch.rand(200, 1, generator=torch.Generator().manual_seed(10)).float()
    torch.testing.assert_close(eval_points(tt, p32), p32[:, 0].double(), rtol=0, atol=1e-12)
