"""TT arithmetic and reductions against dense torch references."""

from __future__ import annotations

import itertools
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import (
    TT,
    Axis,
    Grid,
    add,
    dot,
    eval_indices,
    from_dense,
    full,
    hadamard,
    load,
    mean,
    norm,
    ones,
    orthogonalize,
    rand,
    round,
    save,
    scale,
    sum,
    zeros,
)

DTYPES = [torch.float64, torch.float32]
TOL = {torch.float64: dict(rtol=1e-10, atol=1e-10), torch.float32: dict(rtol=1e-4, atol=1e-4)}


def pair(shape, ranks_a, ranks_b, dtype, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (rand(shape, ranks_a, generator=g, dtype=dtype),
            rand(shape, ranks_b, generator=g, dtype=dtype))


def brute_force_entry(tt: TT, idx: tuple[int, ...]) -> torch.Tensor:
    v = tt.cores[0][:, idx[0], :]
    for c, i in zip(tt.cores[1:], idx[1:], strict=True):
        v = v @ c[:, i, :]
    return v[0, 0]


@pytest.mark.parametrize("dtype", DTYPES)
def test_full_matches_entrywise_products(dtype):
    a = rand((3, 4, 2, 3), [2, 3, 2], generator=torch.Generator().manual_seed(5), dtype=dtype)
    dense = full(a)
    assert dense.shape == (3, 4, 2, 3) and dense.dtype == dtype
    ref = torch.stack([brute_force_entry(a, i) for i in itertools.product(*map(range, a.shape))])
    torch.testing.assert_close(dense.flatten(), ref, **TOL[dtype])
    one = rand((6,), 1, generator=torch.Generator().manual_seed(0), dtype=dtype)
    torch.testing.assert_close(full(one), one.cores[0].flatten())


@pytest.mark.parametrize("dtype", DTYPES)
def test_add_and_operators(dtype):
    shape = (3, 4, 5, 2)
    a, b = pair(shape, [2, 3, 2], [1, 2, 3], dtype)
    A, B = full(a), full(b)
    s = add(a, b)
    assert s.ranks == (1, 3, 5, 5, 1)
    torch.testing.assert_close(full(s), A + B, **TOL[dtype])
    torch.testing.assert_close(full(a + b), A + B, **TOL[dtype])
    torch.testing.assert_close(full(a - b), A - B, **TOL[dtype])
    torch.testing.assert_close(full(-a), -A, **TOL[dtype])
    torch.testing.assert_close(full(a + 2.5), A + 2.5, **TOL[dtype])
    torch.testing.assert_close(full(2.5 + a), A + 2.5, **TOL[dtype])
    torch.testing.assert_close(full(add(2.5, a)), A + 2.5, **TOL[dtype])
    torch.testing.assert_close(full(a - 1), A - 1, **TOL[dtype])
    torch.testing.assert_close(full(1 - a), 1 - A, **TOL[dtype])
    assert (a + 2.5).ranks == (1, 3, 4, 3, 1)
    assert add(a, 0).ranks == a.ranks  # adding zero adds no rank (builtin sum() starts at 0)
    torch.testing.assert_close(full(a + 0.0), A)


def test_add_one_dimensional():
    a, b = pair((7,), 1, 1, torch.float64)
    s = a + b
    assert s.ranks == (1, 1)
    torch.testing.assert_close(full(s), full(a) + full(b))


@pytest.mark.parametrize("dtype", DTYPES)
def test_scale(dtype):
    a, _ = pair((3, 4, 5), 3, 1, dtype)
    A = full(a)
    torch.testing.assert_close(full(scale(a, -3.0)), -3.0 * A, **TOL[dtype])
    torch.testing.assert_close(full(a * 2), 2 * A, **TOL[dtype])
    torch.testing.assert_close(full(2 * a), 2 * A, **TOL[dtype])
    torch.testing.assert_close(full(a / 4), A / 4, **TOL[dtype])
    torch.testing.assert_close(full(scale(a, torch.tensor(0.5))), 0.5 * A, **TOL[dtype])
    assert scale(a, 7.0).ranks == a.ranks
    with pytest.raises(ValueError, match="alpha"):
        scale(a, float("inf"))
    with pytest.raises(TypeError, match="alpha"):
        scale(a, "2")
    with pytest.raises(TypeError, match="'a'"):
        scale(A, 2.0)


@pytest.mark.parametrize("dtype", DTYPES)
def test_hadamard(dtype):
    a, b = pair((3, 4, 5, 2), [2, 3, 2], [3, 1, 2], dtype)
    h = hadamard(a, b)
    assert h.ranks == (1, 6, 3, 4, 1)
    torch.testing.assert_close(full(h), full(a) * full(b), **TOL[dtype])
    torch.testing.assert_close(full(a * b), full(a) * full(b), **TOL[dtype])
    torch.testing.assert_close(full(hadamard(a, 3.0)), 3 * full(a), **TOL[dtype])


@pytest.mark.parametrize("dtype", DTYPES)
def test_reductions(dtype):
    a, b = pair((3, 4, 5, 2), [2, 3, 2], [3, 1, 2], dtype)
    A, B = full(a).double(), full(b).double()
    for got, ref in ((dot(a, b), (A * B).sum()), (norm(a), A.norm()), (sum(a), A.sum()),
                     (mean(a), A.mean())):
        assert got.ndim == 0 and got.dtype == dtype
        torch.testing.assert_close(got.double(), ref, **TOL[dtype])
    assert float(norm(zeros((3, 4)))) == 0.0
    expected = torch.tensor(math.sqrt(60.0), dtype=torch.float64)
    torch.testing.assert_close(norm(ones((3, 4, 5))), expected)


def test_norm_has_no_cancellation():
    # ||x - y|| with y = x + 1e-10 z, x stored in other cores in y: sqrt(dot(x - y, x - y))
    # loses the result to cancellation (dot errors ~1e-16 ||x||^2 >> ||x - y||^2, here it is
    # 10x off), the QR-based norm keeps it.
    g = torch.Generator().manual_seed(3)
    x = rand((4, 5, 6, 3), 3, generator=g)
    z = rand((4, 5, 6, 3), 2, generator=g)
    x_other = orthogonalize(x, "right")
    y = x_other + scale(z, 1e-10)
    true = 1e-10 * float(full(z).norm())
    got = float(norm(x - y))
    assert math.isfinite(got)
    assert abs(got - true) <= 1e-4 * true
    assert float(norm(x - x_other)) <= 1e-13 * float(norm(x))
    assert float(norm(x - x)) <= 1e-14 * float(norm(x))


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    shape=st.lists(st.integers(1, 4), min_size=1, max_size=4).map(tuple),
    ra=st.integers(1, 3),
    rb=st.integers(1, 3),
    seed=st.integers(0, 1000),
)
def test_ops_property(shape, ra, rb, seed):
    a, b = pair(shape, ra, rb, torch.float64, seed)
    A, B = full(a), full(b)
    torch.testing.assert_close(full(a + b), A + B)
    torch.testing.assert_close(full(a * b), A * B)
    torch.testing.assert_close(dot(a, b), (A * B).sum())
    torch.testing.assert_close(norm(a - b), (A - B).norm())
    torch.testing.assert_close(sum(a), A.sum())


def test_grids_and_compatibility_checks():
    gx = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.uniform(0.0, 1.0, 4, name="y"))
    gy = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"), Axis.uniform(0.0, 2.0, 4, name="v"))
    a = from_dense(torch.ones(3, 4, dtype=torch.float64), grid=gx)
    b = from_dense(torch.ones(3, 4, dtype=torch.float64))
    assert (a + b).grid is gx and (b + a).grid is gx and (a * b).grid is gx
    assert (a + 1).grid is gx and scale(a, 2).grid is gx
    with pytest.raises(ValueError, match="grids differ at axis 1"):
        add(a, b.with_grid(gy))
    with pytest.raises(ValueError, match="grids differ"):
        hadamard(a, b.with_grid(gy))
    with pytest.raises(ValueError, match="grids differ"):
        dot(a, b.with_grid(gy))
    with pytest.raises(ValueError, match="shapes differ"):
        add(a, ones((4, 3)))
    with pytest.raises(ValueError, match="float32"):
        add(a, ones((3, 4), dtype=torch.float32))
    with pytest.raises(TypeError, match="'b'"):
        dot(a, torch.ones(3, 4))
    with pytest.raises(TypeError, match="'a'"):
        norm(torch.ones(3))
    with pytest.raises(ValueError, match="'b'"):
        add(a, float("nan"))


def test_full_refuses_huge_tensors():
    big = ones((2**10, 2**10, 2**9))
    with pytest.raises(ValueError, match="entries"):
        full(big)
    # Final size is small, but the first contraction step would need 2**29 entries; the core
    # is an expanded view so building the TT costs no memory.
    wide = TT([torch.zeros(1, 1, 1, dtype=torch.float64).expand(1, 2**19, 2**10),
               torch.zeros(2**10, 2, 1, dtype=torch.float64)])
    with pytest.raises(ValueError, match="intermediate"):
        full(wide)


DEVICES = [
    "cpu",
    pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no GPU")),
]


@pytest.mark.parametrize("device", DEVICES)
def test_device_follows_inputs(device, tmp_path):
    g = torch.Generator(device=device).manual_seed(0)
    a = rand((3, 4, 5), 2, generator=g)
    b = from_dense(torch.ones(3, 4, 5, dtype=torch.float32, device=device))
    assert a.device.type == device and b.device.type == device and b.dtype == torch.float32
    a32 = a.to(dtype=torch.float32)
    for out in (a32 + b, a32 * b, round(a32 + b, 1e-5), a32 + 1.0, scale(a32, 2.0)):
        assert out.device.type == device and out.dtype == torch.float32
    for v in (dot(a32, b), norm(a32), sum(a32), mean(a32), full(a32)):
        assert v.device.type == device
    torch.testing.assert_close(float(sum(a32 * b)), float(full(a32).sum()), rtol=1e-5, atol=1e-5)
    idx = torch.zeros(4, 3, dtype=torch.long, device=device)
    assert eval_indices(a, idx).device.type == device
    save(a, tmp_path / "a.tt")
    back = load(tmp_path / "a.tt")
    assert back.device.type == "cpu"
    torch.testing.assert_close(full(back), full(a).cpu())
    assert load(tmp_path / "a.tt", device=device).device.type == device


def test_tt_container_rejects_bad_cores():
    with pytest.raises(TypeError, match="core 1 must be a torch.Tensor"):
        TT([torch.ones(1, 2, 1, dtype=torch.float64), [1.0]])
    with pytest.raises(TypeError, match="grid"):
        TT([torch.ones(1, 2, 1, dtype=torch.float64)], grid=(2,))
    with pytest.raises(ValueError, match="left rank"):
        TT([torch.ones(1, 2, 2, dtype=torch.float64), torch.ones(3, 2, 1, dtype=torch.float64)])
    with pytest.raises(ValueError, match="3-D"):
        TT([torch.ones(2, 1, dtype=torch.float64)])
