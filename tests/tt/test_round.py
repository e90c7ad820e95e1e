"""Orthogonalization and rounding against dense tensors and matrix SVDs."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import TT, Axis, Grid, from_dense, full, orthogonalize, rand, round, scale, zeros

DTYPES = [torch.float64, torch.float32]
MACH = {torch.float64: 1e-12, torch.float32: 1e-5}


def rel_err(x: torch.Tensor, ref: torch.Tensor) -> float:
    return float((x.double() - ref.double()).norm() / ref.double().norm())


def noisy_tt(dtype=torch.float64, seed=0):
    """A full-rank TT of a low-rank tensor plus small noise, and its dense tensor."""
    g = torch.Generator().manual_seed(seed)
    low = full(rand((5, 6, 5, 4), 3, generator=g))
    noise = torch.randn(low.shape, generator=g, dtype=torch.float64)
    x = low / low.norm() + 1e-2 * noise / noise.norm()
    return from_dense(x.to(dtype), eps=0.0), x


def assert_left_orthogonal(cores, tol):
    for c in cores:
        q = c.reshape(-1, c.shape[2]).double()
        torch.testing.assert_close(q.T @ q, torch.eye(q.shape[1], dtype=q.dtype), atol=tol, rtol=0)


def assert_right_orthogonal(cores, tol):
    for c in cores:
        q = c.reshape(c.shape[0], -1).double()
        torch.testing.assert_close(q @ q.T, torch.eye(q.shape[0], dtype=q.dtype), atol=tol, rtol=0)


@pytest.mark.parametrize("dtype", DTYPES)
def test_error_bound_and_ranks_shrink_with_eps(dtype):
    tt, x = noisy_tt(dtype)
    assert tt.ranks == (1, 5, 20, 4, 1)
    prev = tt.ranks
    for eps in (1e-3, 5e-3, 1e-2, 3e-2, 0.1, 0.5):
        r = round(tt, eps)
        assert rel_err(full(r), x) <= eps + MACH[dtype]
        assert all(a <= b for a, b in zip(r.ranks, prev, strict=True))
        prev = r.ranks
        assert r.dtype == dtype
        assert_left_orthogonal(r.cores[:-1], 100 * MACH[dtype])
    # Around the noise level the low-rank part (rank 3) is what remains.
    assert round(tt, 0.02).ranks == (1, 3, 3, 3, 1)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(eps=st.floats(1e-6, 0.9), seed=st.integers(0, 3))
def test_error_bound_property(eps, seed):
    tt, x = noisy_tt(seed=seed)
    assert rel_err(full(round(tt, eps)), x) <= eps * (1 + 1e-9) + 1e-13


@pytest.mark.parametrize("dtype", DTYPES)
def test_sum_of_duplicates_drops_rank(dtype):
    a = rand((4, 5, 6, 3), [2, 3, 2], generator=torch.Generator().manual_seed(1), dtype=dtype)
    s = a + a + a
    assert s.ranks == (1, 6, 9, 6, 1)
    r = round(s, 10 * MACH[dtype])
    assert r.ranks == (1, 2, 3, 2, 1)
    assert rel_err(full(r), 3 * full(a)) <= 20 * MACH[dtype]


def test_hadamard_square_of_rank_one_is_rank_one():
    a = rand((3, 4, 5), 1, generator=torch.Generator().manual_seed(2))
    r = round(a * a, 1e-12)
    assert r.ranks == (1, 1, 1, 1)
    assert rel_err(full(r), full(a) ** 2) < 1e-12


def test_max_rank_respected_and_optimal_for_matrices():
    m = torch.randn(10, 8, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    s = torch.linalg.svdvals(m)
    tt = from_dense(m, eps=0.0)
    for k in (1, 2, 5):
        r = round(tt, 0.0, max_rank=k)
        assert r.ranks == (1, k, 1)
        err = float((full(r) - m).norm())
        assert math.isclose(err, float(s[k:].norm()), rel_tol=1e-9)
    big, _ = noisy_tt()
    for k in (1, 2, 4):
        assert round(big, 1e-6, max_rank=k).max_rank <= k


@pytest.mark.parametrize("dtype", DTYPES)
def test_orthogonalize(dtype):
    tt = rand((3, 4, 5, 2), [3, 5, 2], generator=torch.Generator().manual_seed(4), dtype=dtype)
    ref = full(tt)
    left = orthogonalize(tt, "left")
    assert_left_orthogonal(left.cores[:-1], 100 * MACH[dtype])
    assert rel_err(full(left), ref) <= 10 * MACH[dtype]
    right = orthogonalize(tt, direction="right")
    assert_right_orthogonal(right.cores[1:], 100 * MACH[dtype])
    assert rel_err(full(right), ref) <= 10 * MACH[dtype]
    # The norm sits in the non-orthogonal end core.
    torch.testing.assert_close(left.cores[-1].double().norm(), ref.double().norm(),
                               rtol=10 * MACH[dtype], atol=0)
    torch.testing.assert_close(right.cores[0].double().norm(), ref.double().norm(),
                               rtol=10 * MACH[dtype], atol=0)


def test_orthogonalize_shrinks_redundant_ranks():
    tt = rand((2, 2, 2), 5, generator=torch.Generator().manual_seed(5))
    assert orthogonalize(tt, "left").ranks == (1, 2, 4, 1)
    assert orthogonalize(tt, "right").ranks == (1, 4, 2, 1)
    assert round(tt, 1e-12).ranks == (1, 2, 2, 1)


def test_zero_tensors_do_not_give_nan():
    for z in (zeros((3, 4, 5)), scale(rand((3, 4, 5), 3), 0.0)):
        r = round(z, 0.1)
        assert r.ranks == (1, 1, 1, 1)
        dense = full(r)
        assert bool(torch.isfinite(dense).all()) and float(dense.abs().max()) == 0.0
        for c in orthogonalize(z, "left").cores + orthogonalize(z, "right").cores:
            assert bool(torch.isfinite(c).all())


def test_one_dimensional_and_grid_kept():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 4, name="x"), Axis.discrete([0, 1, 2], name="m"))
    tt = rand(grid, 2, generator=torch.Generator().manual_seed(6))
    assert round(tt, 1e-3).grid is grid
    assert orthogonalize(tt).grid is grid
    v = rand((6,), 1)
    torch.testing.assert_close(full(round(v, 0.5)), full(v))


def test_bad_arguments():
    tt = rand((3, 3), 2)
    with pytest.raises(ValueError, match="eps"):
        round(tt, -0.1)
    with pytest.raises(ValueError, match="eps"):
        round(tt, float("nan"))
    with pytest.raises(ValueError, match="max_rank"):
        round(tt, 0.1, max_rank=0)
    with pytest.raises(ValueError, match="direction"):
        orthogonalize(tt, "up")
    with pytest.raises(TypeError, match="'tt'"):
        round(torch.ones(3, 3), 0.1)
    bad = TT([torch.tensor([[[1.0], [float("inf")]]], dtype=torch.float64),
              torch.ones(1, 2, 1, dtype=torch.float64)])
    with pytest.raises(ValueError, match="non-finite"):
        round(bad, 0.1)
