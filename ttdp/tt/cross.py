"""TT-Cross: a tensor train of a black-box function on a grid, from few function evaluations.

``cross(fn, grid)`` builds a rank-adaptive tensor cross interpolation (nested pivots, grown by
a residual search on two-site matrices; see :mod:`ttdp.tt._cross_tci`), checks it after every
sweep on a held-out random validation set, stops when the relative error there is at most
``eps``, and finally recompresses the result by SVD rounding. Every grid point is evaluated at
most once per run (cache), in calls of at most ``max_batch`` points. A warm start from a previous
TT takes its index sets (maxvol on its cores) and usually needs a single pass of evaluations.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Literal, NamedTuple

import torch

from .._validate import check_int, check_positive
from ._cross_eval import BudgetExhausted, Evaluator
from ._cross_tci import TCIState
from .evaluate import DEFAULT_MAX_BATCH, eval_indices
from .grid import Grid
from .round import round as tt_round
from .tensor import TT

__all__ = ["cross", "CrossConfig", "CrossInfo", "CrossResult", "StopReason"]


class StopReason(Enum):
    """Why :func:`cross` stopped."""

    CONVERGED = "converged"  # validation error <= eps
    STALLED = "stalled"  # no pivot above machine precision left, or change below change_tol
    MAX_RANK = "max_rank"  # error > eps and every bond that could grow is at max_rank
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
        n_validation: size of the random validation set (evaluated once).
        max_evaluations: budget of real evaluations (validation included), or ``None``.
        change_tol: if set, also stop (``STALLED``) when the validation predictions change by
            less than this (relative) between sweeps.
        pivot_tol: first pivot threshold, in units of ``eps`` times the RMS of ``f`` on the
            validation set; lowered automatically while the error is above ``eps``.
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
    max_evaluations: int | None = None
    change_tol: float | None = None
    pivot_tol: float = 1.0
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
        check_int("seed", self.seed)
        check_positive("pivot_tol", self.pivot_tol)
        if self.inputs not in ("points", "indices"):
            raise ValueError(f"argument 'inputs': expected 'points' or 'indices', got {self.inputs!r}")
        if self.max_evaluations is not None:
            check_int("max_evaluations", self.max_evaluations, minimum=1)
        if self.change_tol is not None:
            check_positive("change_tol", self.change_tol)
        if not isinstance(self.dtype, torch.dtype) or not self.dtype.is_floating_point:
            raise TypeError(f"argument 'dtype': expected a floating torch.dtype, got {self.dtype!r}")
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
        error: relative error on the validation set (``inf`` if nothing was built).
        stop_reason: why it stopped; ``None`` while running.
        requests: points requested including cache hits.
        fn_calls: calls of ``fn`` (each at most ``max_batch`` points).
        fn_seconds: wall time spent inside ``fn``.
        history: ``(sweep, evaluations, error, max_rank)`` after each sweep (sweep 0: start).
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


class _Validation:
    """Held-out points, their values, and the relative error of a TT on them."""

    def __init__(self, idx: torch.Tensor, y: torch.Tensor, max_batch: int) -> None:
        self.idx, self.y = idx, y
        self.keep = torch.ones(y.shape[0], dtype=torch.bool, device=y.device)
        self.max_batch = max_batch
        self.scale = 0.0  # fallback denominator when f vanishes on the set

    def exclude(self, x: torch.Tensor) -> None:
        """Drop points equal to multi-index ``x`` (it became a pivot, so it is not held out)."""
        self.keep &= ~(self.idx == x).all(dim=1)

    def predict(self, cores: list[torch.Tensor]) -> torch.Tensor:
        return eval_indices(TT(cores), self.idx, max_batch=self.max_batch)

    def error(self, pred: torch.Tensor) -> float:
        y, p = self.y[self.keep], pred[self.keep]
        num = float(torch.linalg.vector_norm(p - y))
        den = float(torch.linalg.vector_norm(y))
        if den == 0.0:
            den = math.sqrt(max(y.numel(), 1)) * self.scale
        if den == 0.0:
            return 0.0 if num == 0.0 else math.inf
        return num / den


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
    return _Run(fn, grid, cfg, device, start, callback).run()


class _Run:
    """One cross run: evaluation, validation, sweeps and stopping."""

    def __init__(self, fn, grid, cfg, device, start, callback) -> None:
        self.grid, self.cfg, self.start, self.callback = grid, cfg, start, callback
        self.device, self.dtype = device, cfg.dtype
        self.t0 = time.perf_counter()
        self.gen = torch.Generator(device=device).manual_seed(cfg.seed)
        self.ev = Evaluator(
            fn,
            grid,
            inputs=cfg.inputs,
            dtype=cfg.dtype,
            device=device,
            max_batch=cfg.max_batch,
            max_evaluations=cfg.max_evaluations,
        )
        rtol = 1e2 * torch.finfo(cfg.dtype).eps
        self.state = TCIState(grid.shape, self.ev, self.gen, rtol)
        self.val: _Validation | None = None
        self.history: list[tuple[int, int, float, int]] = []
        self.sweeps = 0
        self.cores: list[torch.Tensor] | None = None
        self.error = math.inf

    # ----- bookkeeping ----------------------------------------------------------------------
    def _info(self, stop: StopReason | None, ranks: tuple[int, ...]) -> CrossInfo:
        ev = self.ev
        return CrossInfo(
            evaluations=ev.evaluations,
            sweeps=self.sweeps,
            ranks=ranks,
            seconds=time.perf_counter() - self.t0,
            error=self.error,
            stop_reason=stop,
            requests=ev.requests,
            fn_calls=ev.calls,
            fn_seconds=ev.seconds,
            history=tuple(self.history),
        )

    def _measure(self) -> torch.Tensor:
        self.cores = self.state.cores()
        pred = self.val.predict(self.cores)
        self.error = self.val.error(pred)
        ranks = self.state.ranks()
        self.history.append((self.sweeps, self.ev.evaluations, self.error, max(ranks)))
        return pred

    def _finish(self, stop: StopReason) -> CrossResult:
        if self.cores is None:  # nothing built: budget ran out during set-up
            if self.start is not None:
                tt = self.start.to(self.device, self.dtype).with_grid(self.grid)
                if self.val is not None:
                    self.error = self.val.error(self.val.predict(tt.cores))
            else:
                tt = TT(
                    [torch.zeros(1, n, 1, dtype=self.dtype, device=self.device)
                     for n in self.grid.shape],
                    self.grid,
                )
            return CrossResult(tt, self._info(stop, tt.ranks))
        tt = TT(self.cores, self.grid)
        if self.cfg.round and tt.d > 1:
            tt = self._round(tt)
        return CrossResult(tt, self._info(stop, tt.ranks))

    def _round(self, tt: TT) -> TT:
        limit = max(self.cfg.eps, self.error)
        for frac in (0.5, 0.1, 0.0):
            cand = tt_round(tt, self.cfg.eps * frac, self.cfg.max_rank)
            err = self.val.error(self.val.predict(cand.cores))
            if err <= limit:
                self.error = err
                return cand
        return tt

    # ----- the run --------------------------------------------------------------------------
    def run(self) -> CrossResult:
        try:
            return self._run()
        except BudgetExhausted:
            if self.cores is not None:
                # the state is consistent (pivots are committed only after their evaluations)
                self._measure()
            return self._finish(StopReason.MAX_EVALUATIONS)

    def _setup(self) -> float | None:
        """Validation set and initial index sets. Returns the scale of f (None: f is zero)."""
        cfg, grid = self.cfg, self.grid
        idx = grid.random_indices(cfg.n_validation, self.gen)
        self.val = _Validation(idx, self.ev(idx), cfg.max_batch)
        y = self.val.y
        if self.start is not None:
            start = self.start.to(self.device, self.dtype)
            self.state.set_from_tt(start.cores, cfg.max_rank)
        else:
            pool_idx, pool_y = idx, y
            # A flat sample proves little (the zero trap): look once more before believing it.
            if bool(pool_y.max() == pool_y.min()):
                extra = grid.random_indices(cfg.n_validation, self.gen)
                pool_idx = torch.cat([pool_idx, extra])
                pool_y = torch.cat([pool_y, self.ev(extra)])
            amax = int(pool_y.abs().argmax())
            if float(pool_y[amax].abs()) == 0.0:
                return None
            seed = pool_idx[amax]
            self.state.set_point(seed)
            self.val.exclude(seed)
        self.state.evaluate_fibers()
        seen = max(float(y.abs().max()), max(float(t.abs().max()) for t in self.state.T))
        self.val.scale = seen
        rms = float(torch.linalg.vector_norm(y)) / math.sqrt(y.numel())
        return rms if rms > 0 else seen

    def _run(self) -> CrossResult:
        cfg, state = self.cfg, self.state
        scale = self._setup()
        d = self.grid.d
        if scale is None:  # zero on every sample, twice: the zero tensor
            self.state.T = [torch.zeros(1, n, 1, dtype=self.dtype, device=self.device)
                            for n in self.grid.shape]
            self.cores = list(self.state.T)
            self.error = 0.0
            self.history.append((0, self.ev.evaluations, 0.0, 1))
            return self._finish(StopReason.CONVERGED)
        tol = cfg.pivot_tol * cfg.eps * scale
        # residuals below this are rounding noise of the interpolation; pivots there are junk
        floor = max(256 * torch.finfo(self.dtype).eps * self.val.scale, 1e-4 * cfg.eps * scale)
        blocks = [cfg.kick_rank] * (d + 1)
        forward = True
        prev = None
        while True:
            pred = self._measure()
            ranks = state.ranks()
            stop_cb = bool(self.callback(self._info(None, ranks))) if self.callback else False
            if self.error <= cfg.eps:
                return self._finish(StopReason.CONVERGED)
            if cfg.change_tol is not None and prev is not None:
                den = float(torch.linalg.vector_norm(pred))
                change = float(torch.linalg.vector_norm(pred - prev)) / max(den, 1e-300)
                if change < cfg.change_tol:
                    return self._finish(StopReason.STALLED)
            prev = pred
            if stop_cb:
                return self._finish(StopReason.CALLBACK)
            if self.sweeps >= cfg.max_sweeps:
                return self._finish(StopReason.MAX_SWEEPS)
            added = 0
            h = self.history
            if len(h) >= 3 and h[-1][2] > 0.5 * h[-2][2]:
                # the last sweep did little: look for error the local searches cannot see
                added += self._global(tol, h[-1][1] - h[-2][1])
            bonds = range(1, d) if forward else range(d - 1, 0, -1)
            for b in bonds:
                k = state.visit(b, blocks[b], tol, cfg.max_rank)
                added += k
                if k >= blocks[b]:
                    blocks[b] = min(2 * blocks[b], cfg.max_block)
                elif k == 0:
                    blocks[b] = max(cfg.kick_rank, blocks[b] // 2)
            self.sweeps += 1
            forward = not forward
            if added == 0:
                if all(_saturated(state, b, cfg.max_rank) for b in range(1, d)):
                    self._measure()
                    return self._finish(StopReason.MAX_RANK)
                if tol <= floor:
                    self._measure()
                    return self._finish(StopReason.STALLED)
                tol = max(floor, tol * min(0.25, max(0.02, cfg.eps / self.error)))


    def _global(self, tol: float, last_cost: int) -> int:
        """Global pivots at the worst points of a fresh random sample (see ``add_points``).

        The sample costs about an eighth of the last sweep's evaluations.
        """
        cfg = self.cfg
        n = min(max(last_cost // 8, 32), cfg.n_validation)
        idx = self.grid.random_indices(n, self.gen)
        y = self.ev(idx)
        err = (eval_indices(TT(self.state.cores()), idx, max_batch=cfg.max_batch) - y).abs()
        order = err.argsort(descending=True)[: 2 * cfg.kick_rank]
        order = order[err[order] > tol]
        if order.numel() == 0:
            return 0
        return self.state.add_points(idx[order], tol, cfg.max_rank)


def _saturated(state: TCIState, b: int, max_rank: int) -> bool:
    rl, rb, rr = state.rank(b - 1), state.rank(b), state.rank(b + 1)
    n_l, n_r = state.shape[b - 1], state.shape[b]
    return rb >= min(max_rank, rl * n_l, n_r * rr)
