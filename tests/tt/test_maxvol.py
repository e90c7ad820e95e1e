"""maxvol / rect_maxvol against brute force: local maximality of the volume, coefficients."""

from __future__ import annotations

import itertools

import pytest
import torch

from ttdp.tt import maxvol, rect_maxvol


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _det(a: torch.Tensor, rows) -> float:
    return abs(float(torch.linalg.det(a[list(rows)])))


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_maxvol_is_a_local_maximum_and_interpolates(dtype):
    a = torch.randn(40, 4, generator=_gen(1), dtype=torch.float64).to(dtype)
    tol = 1.05
    piv, coef = maxvol(a, tol=tol)
    assert piv.dtype == torch.long and piv.shape == (4,)
    assert len(set(piv.tolist())) == 4
    atol = 1e-12 if dtype == torch.float64 else 1e-4
    torch.testing.assert_close(coef[piv], torch.eye(4, dtype=dtype), atol=atol, rtol=0)
    torch.testing.assert_close(coef @ a[piv], a, atol=100 * atol, rtol=0)
    assert float(coef.abs().max()) <= tol + 10 * atol
    # brute force: no single row swap grows |det| by more than tol
    a64 = a.double()
    base = _det(a64, piv.tolist())
    for i in range(40):
        if i in piv.tolist():
            continue
        for j in range(4):
            rows = piv.tolist()
            rows[j] = i
            assert _det(a64, rows) <= tol * base * (1 + 1e-5)


def test_maxvol_close_to_global_maximum_on_small_matrix():
    a = torch.randn(9, 3, generator=_gen(2), dtype=torch.float64)
    piv, _ = maxvol(a, tol=1.0)
    best = max(_det(a, rows) for rows in itertools.combinations(range(9), 3))
    # a local maximum with tol = 1 is within r^(r/2) of the global one; usually equal
    assert _det(a, piv.tolist()) >= best / 3**1.5


def test_maxvol_batched_equals_one_by_one():
    a = torch.randn(3, 2, 30, 5, generator=_gen(3), dtype=torch.float64)
    piv, coef = maxvol(a)
    assert piv.shape == (3, 2, 5) and coef.shape == (3, 2, 30, 5)
    for i in range(3):
        for j in range(2):
            p1, c1 = maxvol(a[i, j])
            assert torch.equal(p1, piv[i, j])
            torch.testing.assert_close(c1, coef[i, j])


@pytest.mark.parametrize("rank", [0, 1, 2])
def test_maxvol_rank_deficient(rank):
    g = _gen(4)
    a = torch.randn(30, rank, generator=g, dtype=torch.float64) @ torch.randn(
        rank, 5, generator=g, dtype=torch.float64
    )
    piv, coef = maxvol(a)
    assert len(set(piv.tolist())) == 5
    assert bool(torch.isfinite(coef).all())
    torch.testing.assert_close(coef @ a[piv], a, atol=1e-10, rtol=0)


def test_maxvol_square_and_errors():
    a = torch.randn(4, 4, generator=_gen(5), dtype=torch.float64)
    piv, _ = maxvol(a)
    assert sorted(piv.tolist()) == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="'a'"):
        maxvol(torch.zeros(3, 4, dtype=torch.float64))
    with pytest.raises(ValueError, match="NaN"):
        maxvol(torch.full((5, 2), float("nan")))
    with pytest.raises(ValueError, match="'tol'"):
        maxvol(torch.randn(5, 2), tol=0.5)
    with pytest.raises(TypeError):
        maxvol(torch.ones(5, 2, dtype=torch.long))


def test_rect_maxvol_greedy_rows_and_pseudo_inverse():
    a = torch.randn(50, 4, generator=_gen(6), dtype=torch.float64)
    piv, coef = rect_maxvol(a, 9)
    sq, _ = maxvol(a)
    assert piv.shape == (9,) and len(set(piv.tolist())) == 9
    assert torch.equal(piv[:4], sq)
    torch.testing.assert_close(coef, a @ torch.linalg.pinv(a[piv]), atol=1e-10, rtol=0)
    torch.testing.assert_close(coef @ a[piv], a, atol=1e-10, rtol=0)
    # independent check of the greedy rule: each added row has the largest coefficient norm
    for t in range(4, 9):
        c = a @ torch.linalg.pinv(a[piv[:t]])
        norms = (c * c).sum(1)
        norms[piv[:t]] = -1
        assert int(norms.argmax()) == int(piv[t])


def test_rect_maxvol_batched_and_errors():
    a = torch.randn(2, 20, 3, generator=_gen(7), dtype=torch.float64)
    piv, coef = rect_maxvol(a, 5)
    assert piv.shape == (2, 5) and coef.shape == (2, 20, 5)
    for i in range(2):
        p1, _ = rect_maxvol(a[i], 5)
        assert torch.equal(p1, piv[i])
    with pytest.raises(ValueError, match="count"):
        rect_maxvol(a, 2)
    with pytest.raises(ValueError, match="count"):
        rect_maxvol(a, 21)
