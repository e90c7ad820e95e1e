"""Values of a TT at integer multi-indices and at points (multilinear grid interpolation)."""

from __future__ import annotations

from collections.abc import Callable

import torch

from .._validate import check_int, check_tensor
from .grid import Grid, OutOfRange
from .tensor import TT

__all__ = ["eval_indices", "eval_points", "point_slices", "DEFAULT_MAX_BATCH"]

DEFAULT_MAX_BATCH = 2**16
# Elements of one (B, r, r') slice batch. Gathered slices are streamed once, so a batch that
# stays in L2 cache (~2 MiB in float64) runs 3-5x faster than a large one (measured on CPU).
_CHUNK_BUDGET = 2**18
_MIN_CHUNK = 256
# A core with at most this many nodes is contracted by one GEMM, (B, r) @ (r, n r'), followed by
# a row pick: n times the flops of gathering (B, r, r') slices, but dense GEMM is ~50x faster
# per element than gather + batched matrix-vector products, so it wins for n below ~50.
_GEMM_MAX_NODES = 48


def _chunk(tt: TT, max_batch: int) -> int:
    widest = max(c.shape[0] * c.shape[2] for c in tt.cores)
    return max(1, min(max_batch, max(_MIN_CHUNK, _CHUNK_BUDGET // max(widest, 1))))


# pick(k, s, e) -> (i0, i1, w) for rows s:e of core k; i1 and w are None for an exact lookup.
_Pick = Callable[[int, int, int], tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]]


def _apply_core(
    core: torch.Tensor,
    perm: torch.Tensor,
    v: torch.Tensor | None,
    i0: torch.Tensor,
    i1: torch.Tensor | None,
    w: torch.Tensor | None,
) -> torch.Tensor:
    """``v (B, r) -> (B, r')``: ``v`` times the core slice at ``i0`` (or interpolated to ``w``)."""
    r, n, rr = core.shape
    b = i0.shape[0]
    if v is None:  # first core, r == 1: the slices are the rows themselves
        rows0 = perm[i0, 0]
        return rows0 if i1 is None else torch.lerp(rows0, perm[i1, 0], w[:, None])
    if n <= _GEMM_MAX_NODES:
        u = (v @ core.reshape(r, n * rr)).view(b * n, rr)
        base = torch.arange(b, device=v.device) * n
        out0 = u[base + i0]
        return out0 if i1 is None else torch.lerp(out0, u[base + i1], w[:, None])
    out0 = torch.bmm(v.unsqueeze(1), perm[i0]).squeeze(1)
    if i1 is None:
        return out0
    return torch.lerp(out0, torch.bmm(v.unsqueeze(1), perm[i1]).squeeze(1), w[:, None])


def _contract(tt: TT, n: int, chunk: int, pick: _Pick) -> torch.Tensor:
    out = torch.empty(n, dtype=tt.dtype, device=tt.device)
    perm = [c.permute(1, 0, 2).contiguous() for c in tt.cores]  # (n, r, r') for row gathers
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        v = None
        for k, core in enumerate(tt.cores):
            v = _apply_core(core, perm[k], v, *pick(k, s, e))
        out[s:e] = v[:, 0]
    return out


def eval_indices(
    tt: TT, indices: torch.Tensor, *, max_batch: int = DEFAULT_MAX_BATCH
) -> torch.Tensor:
    """TT entries at integer multi-indices.

    Args:
        tt: the tensor train.
        indices: ``(N, d)`` long, entry ``k`` in ``[0, n_k)``.
        max_batch: most indices contracted at once (memory bound).

    Returns:
        ``(N,)`` tensor, dtype and device of ``tt``.
    """
    check_tensor("indices", indices, (None, tt.d), floating=False)
    check_int("max_batch", max_batch, minimum=1)
    indices = indices.to(tt.device)
    if indices.numel():
        shape = torch.tensor(tt.shape, device=tt.device)
        if bool((indices < 0).any()) or bool((indices >= shape).any()):
            raise ValueError(
                f"argument 'indices': entries must lie in [0, n_k) for shape {tt.shape}"
            )

    def pick(k: int, s: int, e: int):
        return indices[s:e, k], None, None

    return _contract(tt, indices.shape[0], _chunk(tt, max_batch), pick)


def point_slices(
    core: torch.Tensor, i0: torch.Tensor, i1: torch.Tensor, w: torch.Tensor
) -> torch.Tensor:
    """Core slices interpolated linearly between neighbouring nodes.

    Args:
        core: ``(r, n, r')``.
        i0, i1: ``(N,)`` long neighbour indices; ``w``: ``(N,)`` weight of ``i1``.

    Returns:
        ``(N, r, r')`` = ``(1 - w) core[:, i0] + w core[:, i1]``.
    """
    perm = core.permute(1, 0, 2)
    w = w.to(core.dtype)[:, None, None]
    return torch.lerp(perm[i0], perm[i1], w)


def eval_points(
    tt: TT,
    points: torch.Tensor,
    *,
    grid: Grid | None = None,
    out_of_range: OutOfRange = "clamp",
    max_batch: int = DEFAULT_MAX_BATCH,
) -> torch.Tensor:
    """TT values at points: multilinear interpolation on continuous axes, exact on discrete ones.

    Because the TT is linear in each core, multilinear interpolation of the full tensor equals
    interpolating each core slice, so the cost is ``O(N d r^2)``.

    Args:
        tt: the tensor train.
        points: ``(N, d)`` float, in grid units (discrete axes carry their values).
        grid: grid to use (default ``tt.grid``).
        out_of_range: ``"clamp"`` (constant extrapolation) or ``"raise"``.
        max_batch: most points contracted at once.

    Returns:
        ``(N,)`` tensor, dtype and device of ``tt``.
    """
    grid = grid if grid is not None else tt.grid
    if grid is None:
        raise ValueError("argument 'grid': the TT has no grid; pass grid= to evaluate at points")
    if grid.shape != tt.shape:
        raise ValueError(
            f"argument 'grid': grid shape {grid.shape} does not match TT shape {tt.shape}"
        )
    check_tensor("points", points, (None, tt.d), floating=True)
    check_int("max_batch", max_batch, minimum=1)
    # Locate in the wider of the two dtypes: float32 points on a float64 TT would otherwise get
    # float32 interpolation weights (errors ~1e-7 * x / h, large on fine grids).
    points = points.to(device=tt.device, dtype=torch.promote_types(points.dtype, tt.dtype))
    i0, i1, w = grid.locate(points, out_of_range)
    w = w.to(tt.dtype)
    exact = [a.is_discrete for a in grid.axes]  # discrete axes: i1 == i0, no interpolation

    def pick(k: int, s: int, e: int):
        if exact[k]:
            return i0[s:e, k], None, None
        return i0[s:e, k], i1[s:e, k], w[s:e, k]

    return _contract(tt, points.shape[0], _chunk(tt, max_batch), pick)
