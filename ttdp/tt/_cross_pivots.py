"""Global pivots of a cross run: points where the local sweeps of :class:`TCIState` do not look.

A sweep only searches the fibres through its current pivots. Error elsewhere (a slice that holds
a small share of the grid, a sparse kink, the points a convergence check found) is brought in by
adding the worst of some fresh or held-out points as pivots (:meth:`TCIState.add_points`). Each
function returns the number of pivots it added; ``tol`` is the residual below which a point is
not worth a pivot; ``cfg`` is the run's :class:`~ttdp.tt.cross.CrossConfig` (not imported:
``cross`` imports the run, which imports this module).
"""

from __future__ import annotations

from typing import Any

import torch

from ._cross_eval import Evaluator
from ._cross_tci import TCIState
from ._cross_valid import Validation, is_sparse
from .evaluate import eval_indices
from .grid import Grid
from .tensor import TT

__all__ = ["slice_pivots", "held_out_pivots", "global_pivots", "saturated", "SLICE_SAMPLE"]

SLICE_SAMPLE = 32
"""Fresh points drawn on each failing slice per sweep (see :func:`slice_pivots`)."""


def slice_pivots(state: TCIState, val: Validation, grid: Grid, ev: Evaluator,
                 gen: torch.Generator, cfg: Any, tol: float) -> int:
    """Global pivots on the slices whose validation error exceeds ``slice_factor * eps``.

    For each of the worst such slices (at most ``max_block``), fresh random points on the
    slice are evaluated, and the one with the largest residual becomes a global pivot
    (:meth:`TCIState.add_points`), if above ``tol``. A slice that holds a small share of the
    grid barely moves the relative error over the whole grid, so neither the local searches
    nor the global pivots of :func:`global_pivots` are drawn to it.
    """
    per = val.per_slice
    if per.numel() == 0:
        return 0
    bad = (per > cfg.slice_factor * cfg.eps).nonzero().squeeze(1)
    if bad.numel() == 0:
        return 0
    bad = bad[per[bad].argsort(descending=True)[: cfg.max_block]]
    axis = torch.searchsorted(val.offsets, bad, right=True) - 1
    node = bad - val.offsets[axis]
    m = SLICE_SAMPLE
    idx = grid.random_indices(bad.numel() * m, gen)
    rows = torch.arange(idx.shape[0], device=idx.device)
    dev = idx.device
    idx[rows, axis.to(dev).repeat_interleave(m)] = node.to(dev).repeat_interleave(m)
    y = ev(idx)
    err = (eval_indices(TT(state.cores()), idx, max_batch=cfg.max_batch) - y).abs()
    err, best = err.view(bad.numel(), m).max(dim=1)
    pick = best + torch.arange(bad.numel(), device=best.device) * m
    pick = pick[err > tol]
    if pick.numel() == 0:
        return 0
    return state.add_points(idx[pick], tol, cfg.max_rank)


def held_out_pivots(state: TCIState, val: Validation, cfg: Any, tol: float,
                    count: int) -> int:
    """Global pivots through the held-out points of largest error (they then leave the
    validation set): the error a check found where the sweeps did not look."""
    x = val.worst(count, tol)
    if x.shape[0] == 0:
        return 0
    val.exclude(x)
    return state.add_points(x, tol, cfg.max_rank)


def global_pivots(state: TCIState, val: Validation, grid: Grid, ev: Evaluator,
                  gen: torch.Generator, cfg: Any, tol: float, last_cost: int) -> int:
    """Global pivots at the worst points of a fresh random sample (see ``add_points``) and
    at the held-out points of largest error.

    The sample costs about an eighth of the last sweep's evaluations (``last_cost``).
    """
    n = min(max(last_cost // 8, 32), cfg.n_validation)
    idx = grid.random_indices(n, gen)
    y = ev(idx)
    err = (eval_indices(TT(state.cores()), idx, max_batch=cfg.max_batch) - y).abs()
    order = err.argsort(descending=True)[: cfg.kick_rank]
    order = order[err[order] > tol]
    sparse = is_sparse(val.carriers, val.size)
    held = val.worst(cfg.kick_rank if sparse else 0, tol)
    val.exclude(held)
    x = torch.cat([idx[order], held])
    if x.shape[0] == 0:
        return 0
    return state.add_points(x, tol, cfg.max_rank)


def saturated(state: TCIState, b: int, max_rank: int) -> bool:
    """Bond ``b`` holds as many pivots as its neighbours (or ``max_rank``) allow."""
    rl, rb, rr = state.rank(b - 1), state.rank(b), state.rank(b + 1)
    n_l, n_r = state.shape[b - 1], state.shape[b]
    return rb >= min(max_rank, rl * n_l, n_r * rr)
