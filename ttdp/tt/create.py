"""Constructors: constant TTs (zeros, ones, const), random TTs, and TT-SVD of a dense tensor."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from .._validate import check_finite, check_int, check_positive, check_real
from .grid import Grid
from .round import truncation_rank
from .tensor import TT

__all__ = ["zeros", "ones", "const", "rand", "from_dense"]

Shape = Sequence[int] | Grid


def _resolve_shape(shape: Shape, grid: Grid | None) -> tuple[tuple[int, ...], Grid | None]:
    if grid is not None and not isinstance(grid, Grid):
        raise TypeError(f"argument 'grid': expected a Grid or None, got {type(grid).__name__}")
    if isinstance(shape, Grid):
        if grid is not None and grid != shape:
            raise ValueError("argument 'grid': differs from the Grid passed as 'shape'")
        return shape.shape, shape
    if isinstance(shape, (str, bytes)) or not isinstance(shape, Sequence):
        raise TypeError(
            f"argument 'shape': expected a sequence of ints or a Grid, got {type(shape).__name__}"
        )
    dims = tuple(shape)
    if len(dims) == 0:
        raise ValueError("argument 'shape': expected at least one dimension, got ()")
    for k, n in enumerate(dims):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"argument 'shape': entry {k} must be an int >= 1, got {n!r}")
    if grid is not None and grid.shape != dims:
        raise ValueError(f"argument 'grid': grid shape {grid.shape} does not match shape {dims}")
    return dims, grid


def _resolve_dtype(dtype: torch.dtype | None) -> torch.dtype:
    if dtype is None:
        return torch.float64
    if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
        raise TypeError(f"argument 'dtype': expected a floating torch.dtype, got {dtype!r}")
    return dtype


def const(
    value: float,
    shape: Shape,
    *,
    grid: Grid | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """The constant tensor ``value`` as a rank-1 TT.

    Args:
        value: finite real number (or a one-element tensor).
        shape: ``(n_1, ..., n_d)`` ints ``>= 1``, or a Grid (which then becomes the TT's grid).
        grid: optional grid of that shape.
        device: device of the cores (default CPU).
        dtype: floating dtype of the cores (default float64).

    Returns:
        TT with all ranks 1; core 0 holds ``value``, the others ones.
    """
    v = check_real("value", value)
    dims, grid = _resolve_shape(shape, grid)
    dt = _resolve_dtype(dtype)
    cores = [torch.ones(1, n, 1, device=device, dtype=dt) for n in dims]
    cores[0] = cores[0] * v
    return TT(cores, grid)


def zeros(
    shape: Shape,
    *,
    grid: Grid | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """The zero tensor as a rank-1 TT (see :func:`const` for the arguments)."""
    return const(0.0, shape, grid=grid, device=device, dtype=dtype)


def ones(
    shape: Shape,
    *,
    grid: Grid | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """The all-ones tensor as a rank-1 TT (see :func:`const` for the arguments)."""
    return const(1.0, shape, grid=grid, device=device, dtype=dtype)


def rand(
    shape: Shape,
    ranks: int | Sequence[int],
    *,
    generator: torch.Generator | None = None,
    grid: Grid | None = None,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """A TT with independent Gaussian core entries.

    Core ``k`` has entries ``N(0, 1 / r_{k-1})``, so each entry of the full tensor has mean 0 and
    variance 1 whatever the ranks. The numbers are drawn in float64 and then cast, so a seeded
    generator gives the same tensor (up to rounding) in every dtype.

    Args:
        shape: ``(n_1, ..., n_d)`` ints ``>= 1``, or a Grid (which then becomes the TT's grid).
        ranks: one interior rank for all bonds, or ``d - 1`` interior ranks ``(r_1, ..., r_{d-1})``.
        generator: optional seeded generator (its device is used when ``device`` is None).
        grid: optional grid of that shape.
        device: device of the cores.
        dtype: floating dtype of the cores (default float64).

    Returns:
        TT with ranks ``(1, r_1, ..., r_{d-1}, 1)``.
    """
    dims, grid = _resolve_shape(shape, grid)
    dt = _resolve_dtype(dtype)
    d = len(dims)
    if isinstance(ranks, int) and not isinstance(ranks, bool):
        check_int("ranks", ranks, minimum=1)
        inner = [ranks] * (d - 1)
    elif isinstance(ranks, Sequence) and not isinstance(ranks, (str, bytes)):
        inner = list(ranks)
        if len(inner) != d - 1:
            raise ValueError(
                f"argument 'ranks': expected an int or {d - 1} interior ranks, got {len(inner)}"
            )
        for k, r in enumerate(inner):
            check_int(f"ranks[{k}]", r, minimum=1)
    else:
        raise TypeError(f"argument 'ranks': expected an int or a sequence of ints, got {ranks!r}")
    if device is None and generator is not None:
        device = generator.device
    full = [1, *inner, 1]
    cores = []
    for k, n in enumerate(dims):
        c = torch.randn(
            full[k], n, full[k + 1], generator=generator, device=device, dtype=torch.float64
        )
        cores.append((c / math.sqrt(full[k])).to(dt))
    return TT(cores, grid)


def from_dense(
    array: torch.Tensor,
    *,
    eps: float = 1e-12,
    max_rank: int | None = None,
    grid: Grid | None = None,
) -> TT:
    """TT-SVD: decompose a dense tensor with relative Frobenius error ``<= eps``.

    Sequential truncated SVDs of the unfoldings, each discarding at most
    ``eps * ||array|| / sqrt(d - 1)``, so ``||TT - array|| <= eps * ||array||`` when ``max_rank``
    does not bind. Ranks come out minimal for that tolerance (exact TT ranks for ``eps`` above
    the dtype's rounding level; with float32 use ``eps`` of about ``1e-6`` or more, or numerical
    noise is kept as extra rank).

    Args:
        array: ``(n_1, ..., n_d)`` finite tensor; floating dtypes are kept, others become
            float64; the TT lives on the array's device.
        eps: relative Frobenius error, ``>= 0``.
        max_rank: optional cap on every rank (then the error may exceed ``eps``).
        grid: optional grid of the array's shape.

    Returns:
        TT whose cores ``0..d-2`` are left-orthogonal.
    """
    if not isinstance(array, torch.Tensor):
        try:
            array = torch.as_tensor(array)
        except (TypeError, ValueError, RuntimeError):
            raise TypeError(
                f"argument 'array': expected a torch.Tensor, got {type(array).__name__}"
            ) from None
    if not array.is_floating_point():
        if array.is_complex():
            raise TypeError("argument 'array': complex tensors are not supported")
        array = array.to(torch.float64)
    if array.ndim == 0 or array.numel() == 0:
        raise ValueError(
            f"argument 'array': expected a tensor with >= 1 dimension and no empty axis, "
            f"got shape {tuple(array.shape)}"
        )
    check_finite("array", array)
    eps = check_positive("eps", eps, allow_zero=True)
    if max_rank is not None:
        check_int("max_rank", max_rank, minimum=1)
    dims, grid = _resolve_shape(tuple(array.shape), grid)
    d = len(dims)
    if d == 1:
        return TT([array.reshape(1, dims[0], 1).clone()], grid)
    nrm = float(torch.linalg.vector_norm(array).item())
    delta = eps * nrm / math.sqrt(d - 1)
    cores = []
    rest = array.reshape(1, -1)
    r = 1
    for k in range(d - 1):
        mat = rest.reshape(r * dims[k], -1)
        u, s, vh = torch.linalg.svd(mat, full_matrices=False)
        rk = truncation_rank(s, delta, max_rank)
        cores.append(u[:, :rk].reshape(r, dims[k], rk))
        rest = s[:rk, None] * vh[:rk]
        r = rk
    cores.append(rest.reshape(r, dims[-1], 1))
    return TT(cores, grid)
