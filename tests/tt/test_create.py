"""Constructors and TT-SVD against dense tensors built independently from random cores."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import TT, Axis, Grid, const, from_dense, ones, rand, zeros

DTYPES = [torch.float64, torch.float32]


def dense_from_cores(cores: list[torch.Tensor]) -> torch.Tensor:
    """Contract TT cores to the dense tensor (test-local reference)."""
    out = cores[0][0]
    for c in cores[1:]:
        out = torch.tensordot(out, c, dims=([out.ndim - 1], [0]))
    return out[..., 0]


def feasible_ranks(shape: tuple[int, ...], ranks: list[int]) -> list[int]:
    """Clamp interior ranks to what a generic TT of this shape can have."""
    full = [1, *ranks, 1]
    for k in range(1, len(full) - 1):
        full[k] = min(full[k], full[k - 1] * shape[k - 1])
    for k in range(len(full) - 2, 0, -1):
        full[k] = min(full[k], full[k + 1] * shape[k])
    return full


def low_rank_dense(shape, ranks, seed):
    """Dense tensor with TT ranks exactly ``ranks`` (generic random cores, feasible ranks)."""
    g = torch.Generator().manual_seed(seed)
    full = feasible_ranks(shape, list(ranks))
    cores = [torch.randn(full[k], n, full[k + 1], generator=g, dtype=torch.float64)
             for k, n in enumerate(shape)]
    return dense_from_cores(cores), tuple(full)


def rel_err(x: torch.Tensor, ref: torch.Tensor) -> float:
    return float((x.double() - ref.double()).norm() / ref.double().norm())


@pytest.mark.parametrize("dtype", DTYPES)
def test_constants(dtype):
    shape = (3, 1, 4)
    for tt, v in ((zeros(shape, dtype=dtype), 0.0), (ones(shape, dtype=dtype), 1.0),
                  (const(-2.5, shape, dtype=dtype), -2.5)):
        assert tt.shape == shape and tt.ranks == (1, 1, 1, 1) and tt.dtype == dtype
        torch.testing.assert_close(dense_from_cores(tt.cores), torch.full(shape, v, dtype=dtype))
    assert ones((2, 2)).dtype == torch.float64
    assert const(torch.tensor(3.0), (2,)).cores[0].sum().item() == 6.0


def test_shape_as_grid_and_grid_checks():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.discrete([1, 2], name="m"))
    tt = ones(grid)
    assert tt.grid is grid and tt.shape == (3, 2)
    assert zeros((3, 2), grid=grid).grid is grid
    assert rand(grid, 2, generator=torch.Generator().manual_seed(0)).grid is grid
    with pytest.raises(ValueError, match="grid"):
        ones((3, 3), grid=grid)
    with pytest.raises(ValueError, match="grid"):
        ones(grid, grid=Grid.of(Axis.uniform(0.0, 1.0, 3), Axis.discrete([1, 2])))


@pytest.mark.parametrize(
    "shape, err",
    [((), ValueError), ((3, 0), ValueError), ((3, 2.0), ValueError), ((True, 2), ValueError),
     ("ab", TypeError), (5, TypeError)],
)
def test_bad_shapes(shape, err):
    with pytest.raises(err, match="shape"):
        zeros(shape)


def test_bad_values_and_dtypes():
    with pytest.raises(ValueError, match="value"):
        const(float("nan"), (2,))
    with pytest.raises(TypeError, match="value"):
        const("1", (2,))
    with pytest.raises(ValueError, match="value"):
        const(torch.ones(2), (2,))
    with pytest.raises(TypeError, match="dtype"):
        ones((2,), dtype=torch.int64)


def test_rand_ranks_and_determinism():
    shape = (4, 3, 5, 2)
    a = rand(shape, 3, generator=torch.Generator().manual_seed(1))
    assert a.ranks == (1, 3, 3, 3, 1)
    b = rand(shape, [2, 4, 1], generator=torch.Generator().manual_seed(1))
    assert b.ranks == (1, 2, 4, 1, 1)
    a2 = rand(shape, 3, generator=torch.Generator().manual_seed(1))
    for x, y in zip(a.cores, a2.cores, strict=True):
        assert torch.equal(x, y)
    a32 = rand(shape, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float32)
    assert a32.dtype == torch.float32
    for x, y in zip(a.cores, a32.cores, strict=True):
        torch.testing.assert_close(x.float(), y)
    assert rand((5,), 7).ranks == (1, 1)
    with pytest.raises(ValueError, match="ranks"):
        rand(shape, [2, 2])
    with pytest.raises(ValueError, match="ranks"):
        rand(shape, 0)
    with pytest.raises(TypeError, match="ranks"):
        rand(shape, 2.0)


def test_rand_unit_variance_entries():
    # Entries of the full tensor have variance 1 whatever the ranks (core scaling 1/sqrt(r)).
    g = torch.Generator().manual_seed(0)
    samples = torch.cat([dense_from_cores(rand((6, 6, 6, 6), 8, generator=g).cores).flatten()
                         for _ in range(20)])
    assert abs(float(samples.var()) - 1.0) < 0.15
    assert abs(float(samples.mean())) < 0.1


@pytest.mark.parametrize(
    "shape, ranks",
    [((4, 5, 6, 3), (2, 3, 2)), ((3, 3, 3, 3, 3), (2, 2, 2, 2)), ((7, 2, 5), (3, 4)),
     ((10, 12), (5,)), ((2, 9, 2), (2, 2))],
)
def test_from_dense_exact_recovery_known_ranks(shape, ranks):
    a, full = low_rank_dense(shape, ranks, seed=sum(shape))
    tt = from_dense(a)
    assert tt.ranks == full
    assert rel_err(dense_from_cores(tt.cores), a) < 1e-10
    assert tt.dtype == torch.float64


def test_from_dense_float32():
    a, full = low_rank_dense((4, 5, 6, 3), (2, 3, 2), seed=3)
    tt = from_dense(a.float(), eps=1e-5)
    assert tt.dtype == torch.float32 and tt.ranks == full
    assert rel_err(dense_from_cores(tt.cores), a) < 1e-5


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    shape=st.lists(st.integers(1, 4), min_size=2, max_size=4).map(tuple),
    rank=st.integers(1, 3),
    seed=st.integers(0, 10_000),
)
def test_from_dense_recovery_property(shape, rank, seed):
    a, full = low_rank_dense(shape, [rank] * (len(shape) - 1), seed)
    tt = from_dense(a)
    assert tt.ranks == full
    assert rel_err(dense_from_cores(tt.cores), a) < 1e-10


def test_from_dense_error_bound_and_monotone_ranks():
    a, _ = low_rank_dense((5, 6, 5, 4), (3, 3, 3), seed=7)
    noise = torch.randn(a.shape, generator=torch.Generator().manual_seed(8), dtype=torch.float64)
    x = a / a.norm() + 3e-3 * noise / noise.norm()
    prev = None
    for eps in (1e-6, 1e-3, 3e-3, 1e-2, 1e-1, 0.5):
        tt = from_dense(x, eps=eps)
        assert rel_err(dense_from_cores(tt.cores), x) <= eps * (1 + 1e-9)
        if prev is not None:
            assert all(r <= p for r, p in zip(tt.ranks, prev, strict=True))
        prev = tt.ranks
    exact = from_dense(x, eps=0.0)
    assert rel_err(dense_from_cores(exact.cores), x) < 1e-12
    assert exact.ranks == (1, 5, 20, 4, 1)


def test_from_dense_max_rank_is_eckart_young_for_matrices():
    m = torch.randn(12, 9, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    s = torch.linalg.svdvals(m)
    for k in (1, 3, 8):
        tt = from_dense(m, max_rank=k)
        assert tt.ranks == (1, k, 1)
        err = float((dense_from_cores(tt.cores) - m).norm())
        assert math.isclose(err, float(s[k:].norm()), rel_tol=1e-9)
    a, _ = low_rank_dense((4, 4, 4, 4), (4, 4, 4), seed=1)
    assert from_dense(a, max_rank=2).max_rank == 2


def test_from_dense_cores_left_orthogonal():
    a, _ = low_rank_dense((4, 5, 6), (3, 4), seed=4)
    tt = from_dense(a)
    for c in tt.cores[:-1]:
        q = c.reshape(-1, c.shape[2])
        torch.testing.assert_close(q.T @ q, torch.eye(c.shape[2], dtype=q.dtype))


def test_from_dense_edge_cases():
    v = torch.arange(5, dtype=torch.float64)
    t1 = from_dense(v)
    assert t1.ranks == (1, 1) and torch.equal(dense_from_cores(t1.cores), v)
    z = from_dense(torch.zeros(3, 4, 5))
    assert z.ranks == (1, 1, 1, 1)
    assert bool(torch.isfinite(dense_from_cores(z.cores)).all())
    assert float(dense_from_cores(z.cores).abs().max()) == 0.0
    ti = from_dense(torch.arange(12).reshape(3, 4))
    assert ti.dtype == torch.float64 and ti.ranks == (1, 2, 1)
    tn = from_dense(np.ones((2, 3)))
    assert tn.ranks == (1, 1, 1)
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3), Axis.uniform(0.0, 1.0, 4))
    assert from_dense(torch.ones(3, 4), grid=grid).grid is grid
    with pytest.raises(ValueError, match="grid"):
        from_dense(torch.ones(4, 3), grid=grid)


def test_from_dense_bad_input():
    with pytest.raises(ValueError, match="non-finite"):
        from_dense(torch.tensor([[1.0, float("nan")]]))
    with pytest.raises(ValueError, match="eps"):
        from_dense(torch.ones(2, 2), eps=-1.0)
    with pytest.raises(ValueError, match="max_rank"):
        from_dense(torch.ones(2, 2), max_rank=0)
    with pytest.raises(ValueError, match="array"):
        from_dense(torch.tensor(1.0))
    with pytest.raises(ValueError, match="array"):
        from_dense(torch.ones(2, 0))
    with pytest.raises(TypeError, match="array"):
        from_dense(object())
    assert isinstance(from_dense(torch.ones(2, 2)), TT)
