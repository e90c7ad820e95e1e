"""TT-Cross: a tensor train of a black-box function on a grid, from few function evaluations.

``cross(fn, grid)`` builds a rank-adaptive tensor cross interpolation with nested pivots
(:mod:`ttdp.tt._cross_tci`): pivots are only ever added, each costing one row and one column of
a two-site matrix, found by a residual search on those matrices, plus global pivots through
the worst points of a fresh random sample when the local searches stall. After every sweep the
TT is checked on a held-out random validation set; when the relative error there is at most
``eps`` (and the last sweep found no large residual), a check on fresh points must agree before
the run stops as converged (``CrossConfig.n_check``); then the result is recompressed by SVD
rounding. Every grid point is evaluated at most once per run (cache), in calls of at most
``max_batch`` points. A warm start from a previous TT takes its index sets (maxvol on its cores)
and ranks, and usually needs a single pass of evaluations; a start already within ``eps`` comes
back for the price of the validation set and the check.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Literal, NamedTuple

import torch

from .._validate import check_int, check_positive
from .evaluate import DEFAULT_MAX_BATCH
from .grid import Grid
from .tensor import TT

__all__ = ["cross", "CrossConfig", "CrossInfo", "CrossResult", "StopReason"]


class StopReason(Enum):
    """Why :func:`cross` stopped."""

    # validation error <= eps on the whole set and on every slice, and a check on fresh points
    # agrees: its estimate is <= eps and plus two standard errors <= check_margin * eps
    CONVERGED = "converged"
    # the validation set says eps is reached, but the fresh-point check did not agree (or could
    # not be afforded) and the run could not go on: the result may be worse than eps
    UNCONFIRMED = "unconfirmed"
    STALLED = "stalled"  # no residual above the noise floor found, or change below change_tol
    MAX_RANK = "max_rank"  # error > eps and the bonds that could still grow are at max_rank
    MAX_SWEEPS = "max_sweeps"
    MAX_EVALUATIONS = "max_evaluations"  # the next request would exceed the budget
    CALLBACK = "callback"


@dataclass(frozen=True)
class CrossConfig:
    """Settings of :func:`cross`.

    Attributes:
        eps: target relative error ``||tt - f|| / ||f||`` on the validation set.
        max_rank: largest TT rank.
        max_sweeps: most passes over all bonds (directions alternate).
        kick_rank: pivots tried per bond visit at first; doubles at a bond while all are
            accepted, up to ``max_block``.
        max_block: largest number of pivots added at one bond visit.
        max_batch: most points per call of ``fn``.
        inputs: ``"points"``: ``fn`` gets ``(N, d)`` float grid values (discrete axes carry
            their values); ``"indices"``: ``(N, d)`` long multi-indices.
        n_validation: size of the random validation set (evaluated once). The set is a Latin
            hypercube on the grid: every node of every axis holds about equally many points.
        slice_factor: convergence also needs the RMS error on every one-node slice of every
            axis (one value of a discrete axis, one node of a continuous one), relative to the
            RMS of ``f`` over the whole validation set, to be at most ``slice_factor * eps``.
            A function that is wrong only on a slice holding a small share of the grid (the
            contact node of a pusher's axis, a domain edge) then cannot pass as converged, and
            pivots are sought on the failing slices. ``None``: only the global error counts.
        slice_points: the validation set holds at least this many points per slice (it grows
            to ``slice_points * max(grid.shape)`` if ``n_validation`` is smaller).
        n_check: points of the convergence check. When the validation set says eps is
            reached, the TT is checked on a fresh Latin hypercube that took no part in any
            decision of the run: ``n_check`` points, or ``max(n_check, check_share *
            evaluations so far)`` once the run has seen a validation error above eps carried
            by at most 10 points or 2 % of the set (sparse error, which small samples miss),
            doubled after each check that disagreed on sparse error, and never more than a
            quarter of the evaluations so far. Before any sweep the validation set is such a
            sample and serves as the check. ``CONVERGED`` needs the check's relative error to
            be at most ``eps`` and its upper bound, the estimate plus two standard errors
            (delta method, about 97.7 % one-sided), at most ``check_margin * eps``. When the
            check disagrees, its points of largest error join the validation set (which then
            steers the sweeps to them) and become pivots. No sample sees error confined to a
            share of the grid below about ``3 / n`` (``n`` fresh points, 95 %): a larger check
            narrows that blind spot. ``0``: no check (the validation set alone decides).
        check_share: check size after sparse error, as a share of the evaluations spent so far
            (the more a run has spent, the finer the structure it may have missed).
        check_margin: the check's upper bound may exceed ``eps`` by this factor (``1.0``: the
            bound itself must be within ``eps``; then more runs near ``eps`` sweep once more).
        max_evaluations: budget of real evaluations (validation and checks included), or
            ``None``.
        change_tol: if set, also stop (``STALLED``) when the validation predictions change by
            less than this (relative) between sweeps.
        pivot_tol: first pivot threshold, in units of ``eps`` times the RMS of ``f`` on the
            validation set; lowered automatically while the error is above ``eps``.
        pivot_check: convergence also needs the last sweep's largest new-pivot residual to be
            at most ``pivot_check * eps`` times the RMS of ``f`` (else one more sweep runs, which
            guards against sparse error that the validation set misses); ``None``: off.
        round: recompress the result by SVD rounding (kept only if the validation error stays
            within ``max(eps, error before rounding)``).
        seed: seed of the random choices (validation set, exploration).
        dtype: float dtype of values, cores and the points passed to ``fn``.
        device: device of all work; default: the device of ``start``, else CPU.
    """

    eps: float = 1e-3
    max_rank: int = 64
    max_sweeps: int = 20
    kick_rank: int = 2
    max_block: int = 16
    max_batch: int = DEFAULT_MAX_BATCH
    inputs: Literal["points", "indices"] = "points"
    n_validation: int = 1000
    slice_factor: float | None = 4.0
    slice_points: int = 5
    n_check: int = 500
    check_share: float = 1 / 16
    check_margin: float = 1.25
    max_evaluations: int | None = None
    change_tol: float | None = None
    pivot_tol: float = 1.0
    pivot_check: float | None = 100.0
    round: bool = True
    seed: int = 0
    dtype: torch.dtype = torch.float64
    device: str | torch.device | None = None

    def __post_init__(self) -> None:
        check_positive("eps", self.eps)
        check_int("max_rank", self.max_rank, minimum=1)
        check_int("max_sweeps", self.max_sweeps, minimum=0)
        check_int("kick_rank", self.kick_rank, minimum=1)
        check_int("max_block", self.max_block, minimum=1)
        check_int("max_batch", self.max_batch, minimum=1)
        check_int("n_validation", self.n_validation, minimum=1)
        if self.slice_factor is not None:
            check_positive("slice_factor", self.slice_factor)
        check_int("slice_points", self.slice_points, minimum=1)
        check_int("n_check", self.n_check, minimum=0)
        check_positive("check_share", self.check_share)
        check_positive("check_margin", self.check_margin)
        if self.check_margin < 1.0:
            raise ValueError(
                f"argument 'check_margin': expected a number >= 1, got {self.check_margin}"
            )
        check_int("seed", self.seed)
        check_positive("pivot_tol", self.pivot_tol)
        if self.pivot_check is not None:
            check_positive("pivot_check", self.pivot_check)
        if self.inputs not in ("points", "indices"):
            raise ValueError(
                f"argument 'inputs': expected 'points' or 'indices', got {self.inputs!r}"
            )
        if self.max_evaluations is not None:
            check_int("max_evaluations", self.max_evaluations, minimum=1)
        if self.change_tol is not None:
            check_positive("change_tol", self.change_tol)
        if not isinstance(self.dtype, torch.dtype) or not self.dtype.is_floating_point:
            raise TypeError(
                f"argument 'dtype': expected a floating torch.dtype, got {self.dtype!r}"
            )
        if self.device is not None:
            try:
                torch.device(self.device)
            except (TypeError, RuntimeError):
                raise ValueError(f"argument 'device': not a device: {self.device!r}") from None


@dataclass(frozen=True)
class CrossInfo:
    """Progress and outcome of :func:`cross` (also what ``callback`` receives after each sweep).

    Attributes:
        evaluations: real calls of ``fn`` per point (each grid point counted once).
        sweeps: passes over the bonds done.
        ranks: ``(1, r_1, ..., r_{d-1}, 1)`` of the returned (or current) TT.
        seconds: wall time since the start of the run.
        error: relative error on the validation set's uniformly drawn points (``inf`` if
            nothing was built; points a failed check added for their error are left out).
        stop_reason: why it stopped; ``None`` while running.
        requests: points requested including cache hits.
        fn_calls: calls of ``fn`` (each at most ``max_batch`` points).
        fn_seconds: wall time spent inside ``fn``.
        history: ``(sweep, evaluations, error, max_rank)`` after each sweep (sweep 0: start).
        warm: how ``start`` was used: ``None`` (no start), ``"sets"`` (its index sets and
            ranks started the run) or ``"unchanged"`` (within ``eps`` on the validation set
            already, returned as it is).
        slice_error: worst RMS error over the one-node slices of the axes on the validation
            set, relative to the RMS of ``f`` on the whole set (see ``CrossConfig.slice_factor``).
        check_error: relative error on the last fresh-point check (``nan``: none ran).
        check_bound: its upper bound, estimate plus two standard errors (``nan``: none ran).
        check_points: size of the last check (``0``: none ran).
        checks: checks run (each failed one joined the validation set).
    """

    evaluations: int
    sweeps: int
    ranks: tuple[int, ...]
    seconds: float
    error: float
    stop_reason: StopReason | None = None
    requests: int = 0
    fn_calls: int = 0
    fn_seconds: float = 0.0
    history: tuple[tuple[int, int, float, int], ...] = ()
    warm: str | None = None
    slice_error: float = math.inf
    check_error: float = math.nan
    check_bound: float = math.nan
    check_points: int = 0
    checks: int = 0


class CrossResult(NamedTuple):
    """``(tt, info)``: the tensor train (carrying the grid) and :class:`CrossInfo`."""

    tt: TT
    info: CrossInfo


def _config(config: CrossConfig | None, overrides: dict) -> CrossConfig:
    if config is None:
        config = CrossConfig()
    elif not isinstance(config, CrossConfig):
        raise TypeError(f"argument 'config': expected a CrossConfig, got {type(config).__name__}")
    if overrides:
        names = {f.name for f in dataclasses.fields(CrossConfig)}
        bad = sorted(set(overrides) - names)
        if bad:
            raise TypeError(
                f"cross() got unknown option(s) {bad}; valid CrossConfig fields: {sorted(names)}"
            )
        config = dataclasses.replace(config, **overrides)
    return config


def cross(
    fn: Callable[[torch.Tensor], torch.Tensor],
    grid: Grid,
    config: CrossConfig | None = None,
    *,
    start: TT | None = None,
    callback: Callable[[CrossInfo], bool | None] | None = None,
    **overrides,
) -> CrossResult:
    """Approximate ``fn`` on ``grid`` by a tensor train from few evaluations.

    Args:
        fn: batched function: ``(N, d)`` float points (grid values, dtype/device of the config;
            discrete axes carry their values) -> ``(N,)``; with ``inputs="indices"`` it gets
            ``(N, d)`` long multi-indices instead. Must be finite everywhere on the grid.
        grid: the grid (``d`` axes); the result carries it.
        config: settings (default :class:`CrossConfig`); ``overrides`` replace fields,
            e.g. ``cross(fn, grid, eps=1e-4, max_rank=30)``.
        start: optional TT on the same grid shape (e.g. the previous iterate of a solver): its
            index sets and ranks start the run (warm start).
        callback: called with a :class:`CrossInfo` after each sweep; returning ``True`` stops.

    Returns:
        :class:`CrossResult` ``(tt, info)``; ``tt`` has the config's dtype and device.

    Raises:
        ValueError: ``fn`` returned NaN/inf (the message names the point) or a wrong shape.
        TypeError: bad argument types or unknown override names.
    """
    cfg = _config(config, overrides)
    if not isinstance(grid, Grid):
        raise TypeError(f"argument 'grid': expected a Grid, got {type(grid).__name__}")
    if not callable(fn):
        raise TypeError(f"argument 'fn': expected a callable, got {type(fn).__name__}")
    if callback is not None and not callable(callback):
        raise TypeError(f"argument 'callback': expected a callable, got {type(callback).__name__}")
    if start is not None:
        if not isinstance(start, TT):
            raise TypeError(f"argument 'start': expected a TT or None, got {type(start).__name__}")
        if start.shape != grid.shape:
            raise ValueError(
                f"argument 'start': TT shape {start.shape} does not match grid shape {grid.shape}"
            )
    if cfg.device is not None:
        device = torch.device(cfg.device)
    elif start is not None:
        device = start.device
    else:
        device = torch.device("cpu")
    from ._cross_run import Run  # the engine imports this module's types

    return Run(fn, grid, cfg, device, start, callback).run()
