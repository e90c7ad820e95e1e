"""Values of a TT at integer multi-indices and at points (multilinear grid interpolation)."""

from __future__ import annotations

import torch

from .._validate import check_int, check_tensor
from .grid import Grid, OutOfRange
from .kernels import SliceTable, chain_mv, next_index
from .tensor import TT

__all__ = ["eval_indices", "eval_points", "point_slices", "DEFAULT_MAX_BATCH"]

DEFAULT_MAX_BATCH = 2**16
# Elements of the (B, r) row vectors of one chunk. Each core streams a few such arrays, so chunks
# that stay in L2 cache (~1 MiB in float64) run up to 2x faster than large ones (measured, CPU).
_VECTOR_BUDGET = 2**17


def _chunk(tt: TT, max_batch: int) -> int:
    return max(1, min(max_batch, max(64, _VECTOR_BUDGET // max(tt.ranks))))


def _contract(
    tt: TT, nxt: list, i0: torch.Tensor, w: torch.Tensor | None, chunk: int
) -> torch.Tensor:
    """``(N,)`` values at indices ``i0`` (interpolated to weights ``w`` where ``nxt`` is set)."""
    n = i0.shape[0]
    out = torch.empty(n, dtype=tt.dtype, device=tt.device)
    tables = [SliceTable(c, nx) for c, nx in zip(tt.cores[1:], nxt[1:], strict=True)]
    first = tt.cores[0][0]  # (n_1, r_1): the first core's slices are rows
    for s in range(0, n, chunk):
        ws = None if w is None else w[s : s + chunk]
        out[s : s + chunk] = chain_mv(first, nxt[0], tables, i0[s : s + chunk], ws)[:, 0]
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
    return _contract(tt, [None] * tt.d, indices, None, _chunk(tt, max_batch))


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
        max_batch: most points located and contracted at once: the working memory beyond the
            ``(N,)`` result is ``O(max_batch * (d + r))``.

    Returns:
        ``(N,)`` tensor, dtype and device of ``tt``.

    Raises:
        ValueError: NaN, a value outside the grid with ``"raise"``, or a value on a discrete
            axis that is not one of its choices (in both modes).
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
    wide = torch.promote_types(points.dtype, tt.dtype)
    nxt = [next_index(a, tt.device) for a in grid.axes]
    n = points.shape[0]
    out = torch.empty(n, dtype=tt.dtype, device=tt.device)
    # Locate and contract max_batch points at a time: the (N, d) index and weight arrays of all
    # points at once would take several times the input's memory.
    for s in range(0, max(n, 1), max_batch):
        p = points[s : s + max_batch].to(device=tt.device, dtype=wide)
        # Partners nxt[i0] equal locate's i1 (tested); discrete axes are looked up exactly.
        i0, _, w = grid.locate(p, out_of_range)
        out[s : s + max_batch] = _contract(tt, nxt, i0, w.to(tt.dtype), _chunk(tt, max_batch))
    return out
