"""Orthogonalization (QR sweeps) and rounding (SVD truncation to a relative Frobenius error)."""

from __future__ import annotations

import math
from typing import Literal

import torch

from .._validate import check_int, check_positive
from .tensor import TT

__all__ = ["orthogonalize", "round", "truncation_rank"]


def truncation_rank(s: torch.Tensor, delta: float, max_rank: int | None) -> int:
    """Smallest rank ``r >= 1`` whose discarded singular values have ``sum s_j^2 <= delta^2``.

    Args:
        s: ``(m,)`` singular values, descending.
        delta: allowed Frobenius error of this truncation (absolute).
        max_rank: optional cap applied after the error criterion.
    """
    # err2[j] = squared error when keeping the first j + 1 values; non-increasing in j.
    sq = s.to(torch.float64).square()
    err2 = sq.flip(0).cumsum(0).flip(0)[1:]
    r = 1 + int((err2 > delta * delta).sum().item())
    r = min(r, s.shape[0])
    if max_rank is not None:
        r = min(r, max_rank)
    return max(r, 1)


def _left_qr_sweep(cores: list[torch.Tensor]) -> list[torch.Tensor]:
    """Make cores ``0..d-2`` left-orthogonal; the norm ends up in the last core."""
    out = list(cores)
    for k in range(len(out) - 1):
        r, n, rr = out[k].shape
        q, R = torch.linalg.qr(out[k].reshape(r * n, rr))
        out[k] = q.reshape(r, n, q.shape[1])
        nxt = out[k + 1]
        out[k + 1] = (R @ nxt.reshape(rr, -1)).reshape(R.shape[0], nxt.shape[1], nxt.shape[2])
    return out


def _right_qr_sweep(cores: list[torch.Tensor]) -> list[torch.Tensor]:
    """Make cores ``1..d-1`` right-orthogonal; the norm ends up in the first core."""
    out = list(cores)
    for k in range(len(out) - 1, 0, -1):
        r, n, rr = out[k].shape
        # QR of the transpose: core^T = Q R  =>  core = R^T Q^T with Q^T having orthonormal rows.
        q, R = torch.linalg.qr(out[k].reshape(r, n * rr).mT)
        out[k] = q.mT.reshape(q.shape[1], n, rr)
        prv = out[k - 1]
        out[k - 1] = (prv.reshape(-1, r) @ R.mT).reshape(prv.shape[0], prv.shape[1], R.shape[0])
    return out


def orthogonalize(tt: TT, direction: Literal["left", "right"] = "left") -> TT:
    """The same tensor with orthogonal cores (QR sweeps; ranks may only shrink).

    Args:
        tt: tensor train, cores ``(r_{k-1}, n_k, r_k)``.
        direction: ``"left"``: sweep left to right so that cores ``0..d-2`` are
            left-orthogonal (``core.reshape(r*n, r')`` has orthonormal columns) and the last core
            carries the norm; ``"right"``: sweep right to left so that cores ``1..d-1`` are
            right-orthogonal (``core.reshape(r, n*r')`` has orthonormal rows) and the first core
            carries the norm.

    Returns:
        A new TT on the same grid, dtype and device.
    """
    if not isinstance(tt, TT):
        raise TypeError(f"argument 'tt': expected a TT, got {type(tt).__name__}")
    if direction == "left":
        return TT(_left_qr_sweep(tt.cores), tt.grid)
    if direction == "right":
        return TT(_right_qr_sweep(tt.cores), tt.grid)
    raise ValueError(f"argument 'direction': expected 'left' or 'right', got {direction!r}")


def round(tt: TT, eps: float, max_rank: int | None = None) -> TT:
    """Recompress a TT to the smallest ranks within a relative Frobenius error ``eps``.

    Right-to-left QR sweep, then a left-to-right sweep of truncated SVDs, each discarding at most
    ``eps * ||tt|| / sqrt(d - 1)`` in Frobenius norm; since the discarded parts are orthogonal,
    ``||round(tt) - tt|| <= eps * ||tt||`` whenever ``max_rank`` does not bind (up to rounding of
    the arithmetic, about the dtype's machine epsilon).

    Args:
        tt: tensor train (e.g. a sum or Hadamard product with inflated ranks).
        eps: relative Frobenius error, ``>= 0`` (``0`` drops only exactly dependent directions).
        max_rank: optional cap on every rank (then the error may exceed ``eps``).

    Returns:
        A new TT on the same grid, dtype and device; cores ``0..d-2`` are left-orthogonal.
        A zero tensor comes back as a rank-1 zero TT.
    """
    if not isinstance(tt, TT):
        raise TypeError(f"argument 'tt': expected a TT, got {type(tt).__name__}")
    eps = check_positive("eps", eps, allow_zero=True)
    if max_rank is not None:
        check_int("max_rank", max_rank, minimum=1)
    if tt.d == 1:
        return TT(list(tt.cores), tt.grid)
    cores = _right_qr_sweep(tt.cores)
    nrm = float(torch.linalg.vector_norm(cores[0]).item())
    if not math.isfinite(nrm):
        raise ValueError("argument 'tt': the tensor has non-finite entries (norm is not finite)")
    delta = eps * nrm / math.sqrt(tt.d - 1)
    for k in range(tt.d - 1):
        r, n, rr = cores[k].shape
        u, s, vh = torch.linalg.svd(cores[k].reshape(r * n, rr), full_matrices=False)
        rk = truncation_rank(s, delta, max_rank)
        cores[k] = u[:, :rk].reshape(r, n, rk)
        nxt = cores[k + 1]
        sv = s[:rk, None] * vh[:rk]
        cores[k + 1] = (sv @ nxt.reshape(rr, -1)).reshape(rk, nxt.shape[1], nxt.shape[2])
    return TT(cores, tt.grid)
