"""Values of a TT at integer multi-indices and at points (multilinear grid interpolation)."""

from __future__ import annotations

import torch

from .._validate import check_int, check_tensor
from .grid import Grid, OutOfRange
from .tensor import TT

__all__ = ["eval_indices", "eval_points", "point_slices", "DEFAULT_MAX_BATCH"]

DEFAULT_MAX_BATCH = 2**16
# Upper bound on the elements of one (N, r, r') slice batch; keeps memory near 128 MB in float64.
_SLICE_BUDGET = 2**24


def _chunk(tt: TT, max_batch: int) -> int:
    widest = max(c.shape[0] * c.shape[2] for c in tt.cores)
    return max(1, min(max_batch, _SLICE_BUDGET // max(widest, 1)))


def _contract(slices_fn, tt: TT, n: int, chunk: int) -> torch.Tensor:
    out = torch.empty(n, dtype=tt.dtype, device=tt.device)
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        v = slices_fn(0, s, e)[:, 0, :]  # (B, r1)
        for k in range(1, tt.d):
            v = torch.bmm(v.unsqueeze(1), slices_fn(k, s, e)).squeeze(1)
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
    perm = [c.permute(1, 0, 2) for c in tt.cores]  # (n, r, r') for row gathers

    def slices(k: int, s: int, e: int) -> torch.Tensor:
        return perm[k][indices[s:e, k]]

    return _contract(slices, tt, indices.shape[0], _chunk(tt, max_batch))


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

    def slices(k: int, s: int, e: int) -> torch.Tensor:
        return point_slices(tt.cores[k], i0[s:e, k], i1[s:e, k], w[s:e, k])

    return _contract(slices, tt, points.shape[0], _chunk(tt, max_batch))
