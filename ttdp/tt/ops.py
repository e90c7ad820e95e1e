"""TT reductions and the dense tensor: dot, norm, sum, mean, full.

The entry-wise arithmetic (add, scale, hadamard) lives with the container in
:mod:`ttdp.tt.tensor`, whose operators use it, and is re-exported here so that every TT
operation family is importable from this module.
"""

from __future__ import annotations

import math

import torch

from .tensor import TT, add, check_tt, common_grid, hadamard, scale

__all__ = ["add", "scale", "hadamard", "dot", "norm", "sum", "mean", "full", "MAX_FULL_NUMEL"]

# Largest dense tensor full() builds: 2**28 float64 entries are 2 GiB.
MAX_FULL_NUMEL = 2**28


def dot(a: TT, b: TT) -> torch.Tensor:
    """Inner product ``sum_i a[i] * b[i]``.

    Args:
        a, b: TTs of the same shape, dtype and device.

    Returns:
        0-d tensor (dtype and device of the TTs). Cost ``O(d n r^3)``.
    """
    a, b = check_tt("a", a), check_tt("b", b)
    common_grid(a, b)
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
    a = check_tt("a", a)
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
    a = check_tt("a", a)
    v = a.cores[0].new_ones(1, 1)
    for c in a.cores:
        v = v @ c.sum(dim=1)
    return v.reshape(())


def mean(a: TT) -> torch.Tensor:
    """Mean of all entries (``sum(a) / prod(shape)``); 0-d tensor."""
    a = check_tt("a", a)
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
    a = check_tt("a", a)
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
