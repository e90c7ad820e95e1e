"""TT arithmetic and reductions: add, scale, hadamard, dot, norm, sum, mean, full (dense)."""

from __future__ import annotations

import math

import torch

from .create import _real, const
from .grid import Grid
from .tensor import TT

__all__ = ["add", "scale", "hadamard", "dot", "norm", "sum", "mean", "full", "MAX_FULL_NUMEL"]

# Largest dense tensor full() builds: 2**28 float64 entries are 2 GiB.
MAX_FULL_NUMEL = 2**28

Scalar = float | int | torch.Tensor


def _check_tt(name: str, x: object) -> TT:
    if not isinstance(x, TT):
        raise TypeError(f"argument '{name}': expected a TT, got {type(x).__name__}")
    return x


def _common_grid(a: TT, b: TT) -> Grid | None:
    """Check two TTs can be combined entry-wise; return the grid of the result."""
    if a.shape != b.shape:
        raise ValueError(f"arguments 'a' and 'b': shapes differ, {a.shape} vs {b.shape}")
    if a.dtype != b.dtype or a.device != b.device:
        raise ValueError(
            f"arguments 'a' and 'b': a is {a.dtype} on {a.device}, b is {b.dtype} on {b.device}; "
            "convert one with .to(device, dtype)"
        )
    if a.grid is not None and b.grid is not None and a.grid != b.grid:
        k = next(i for i, (x, y) in enumerate(zip(a.grid.axes, b.grid.axes, strict=True)) if x != y)
        raise ValueError(
            f"arguments 'a' and 'b': grids differ at axis {k} "
            f"('{a.grid.axes[k].name}' vs '{b.grid.axes[k].name}'); use .with_grid() if the "
            "cores really live on the same grid"
        )
    return a.grid if a.grid is not None else b.grid


def add(a: TT | Scalar, b: TT | Scalar) -> TT:
    """Entry-wise sum of two TTs, or of a TT and a scalar.

    Cores are stacked block-diagonally, so ranks add (a scalar adds rank 1, zero adds nothing);
    call :func:`ttdp.tt.round` afterwards to recompress.

    Args:
        a, b: TTs of the same shape, dtype and device (grids equal, or ``None`` on one side),
            or one TT and a finite real scalar.

    Returns:
        TT on the common grid.
    """
    if not isinstance(a, TT) and isinstance(b, TT):
        a, b = b, a
    a = _check_tt("a", a)
    if not isinstance(b, TT):
        v = _real("b", b)
        if v == 0.0:
            return TT(list(a.cores), a.grid)
        b = const(v, a.shape, device=a.device, dtype=a.dtype)
    grid = _common_grid(a, b)
    if a.d == 1:
        return TT([a.cores[0] + b.cores[0]], grid)
    cores = [torch.cat([a.cores[0], b.cores[0]], dim=2)]
    for ca, cb in zip(a.cores[1:-1], b.cores[1:-1], strict=True):
        (ra, n, ra2), (rb, _, rb2) = ca.shape, cb.shape
        c = ca.new_zeros(ra + rb, n, ra2 + rb2)
        c[:ra, :, :ra2] = ca
        c[ra:, :, ra2:] = cb
        cores.append(c)
    cores.append(torch.cat([a.cores[-1], b.cores[-1]], dim=0))
    return TT(cores, grid)


def scale(a: TT, alpha: Scalar) -> TT:
    """``alpha * a`` (ranks unchanged).

    Args:
        a: tensor train.
        alpha: finite real scalar (number or one-element tensor).

    Returns:
        TT on ``a``'s grid; only core 0 is multiplied, the other cores are shared with ``a``.
    """
    a = _check_tt("a", a)
    v = _real("alpha", alpha)
    return TT([a.cores[0] * v, *a.cores[1:]], a.grid)


def hadamard(a: TT | Scalar, b: TT | Scalar) -> TT:
    """Entry-wise product of two TTs (ranks multiply), or of a TT and a scalar.

    Core ``k`` of the result is the Kronecker product of the slices,
    ``C_k[:, i, :] = A_k[:, i, :] (x) B_k[:, i, :]``.

    Args:
        a, b: TTs of the same shape, dtype and device (grids equal or ``None`` on one side),
            or one TT and a scalar.

    Returns:
        TT with ranks ``r_k(a) * r_k(b)`` on the common grid.
    """
    if not isinstance(a, TT) and isinstance(b, TT):
        a, b = b, a
    a = _check_tt("a", a)
    if not isinstance(b, TT):
        return scale(a, b)
    grid = _common_grid(a, b)
    cores = []
    for ca, cb in zip(a.cores, b.cores, strict=True):
        (ra, n, ra2), (rb, _, rb2) = ca.shape, cb.shape
        cores.append(torch.einsum("anb,cnd->acnbd", ca, cb).reshape(ra * rb, n, ra2 * rb2))
    return TT(cores, grid)


def dot(a: TT, b: TT) -> torch.Tensor:
    """Inner product ``sum_i a[i] * b[i]``.

    Args:
        a, b: TTs of the same shape, dtype and device.

    Returns:
        0-d tensor (dtype and device of the TTs). Cost ``O(d n r^3)``.
    """
    a, b = _check_tt("a", a), _check_tt("b", b)
    _common_grid(a, b)
    v = a.cores[0].new_ones(1, 1)
    for ca, cb in zip(a.cores, b.cores, strict=True):
        t = torch.einsum("ac,anb->cnb", v, ca)
        v = torch.einsum("cnb,cnd->bd", t, cb)
    return v.reshape(())


def norm(a: TT) -> torch.Tensor:
    """Frobenius norm.

    Computed from the R factors of a left-to-right QR sweep (the norm of the last, orthogonalized
    core), not as ``sqrt(dot(a, a))``: the latter loses half the digits to cancellation (or gives
    NaN) for small differences such as ``x - y`` with ``x ~ y``.

    Args:
        a: tensor train.

    Returns:
        0-d non-negative tensor (dtype and device of ``a``).
    """
    a = _check_tt("a", a)
    R = a.cores[0].new_ones(1, 1)
    for c in a.cores:
        r, n, rr = c.shape
        m = (R @ c.reshape(r, n * rr)).reshape(R.shape[0] * n, rr)
        R = torch.linalg.qr(m, mode="r").R
    return torch.linalg.vector_norm(R)


def sum(a: TT) -> torch.Tensor:
    """Sum of all entries.

    Args:
        a: tensor train.

    Returns:
        0-d tensor (dtype and device of ``a``).
    """
    a = _check_tt("a", a)
    v = a.cores[0].new_ones(1, 1)
    for c in a.cores:
        v = v @ c.sum(dim=1)
    return v.reshape(())


def mean(a: TT) -> torch.Tensor:
    """Mean of all entries (``sum(a) / prod(shape)``); 0-d tensor."""
    a = _check_tt("a", a)
    return sum(a) / float(math.prod(a.shape))


def full(a: TT) -> torch.Tensor:
    """The dense tensor.

    Args:
        a: tensor train of shape ``(n_1, ..., n_d)``.

    Returns:
        ``(n_1, ..., n_d)`` tensor (dtype and device of ``a``).

    Raises:
        ValueError: if the dense tensor, or an intermediate of the contraction, would hold more
            than ``MAX_FULL_NUMEL`` (2**28) entries.
    """
    a = _check_tt("a", a)
    numel = math.prod(a.shape)
    if numel > MAX_FULL_NUMEL:
        raise ValueError(
            f"argument 'a': the dense tensor of shape {a.shape} would have {numel} entries, more "
            f"than the limit {MAX_FULL_NUMEL}; evaluate at indices or points instead"
        )
    left = 1
    for k, c in enumerate(a.cores):
        left *= c.shape[1]
        if left * c.shape[2] > MAX_FULL_NUMEL:
            raise ValueError(
                f"argument 'a': contracting to dense needs an intermediate of {left * c.shape[2]} "
                f"entries after core {k} (ranks {a.ranks}); round the TT first"
            )
    out = a.cores[0].reshape(a.shape[0], -1)
    for c in a.cores[1:]:
        r, n, rr = c.shape
        out = (out @ c.reshape(r, n * rr)).reshape(-1, rr)
    return out.reshape(a.shape)
