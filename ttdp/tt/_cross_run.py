"""The sweep loop of ``cross``: validation, pivot sweeps, stopping, rounding (the global pivots,
where the local sweeps do not look, are :mod:`ttdp.tt._cross_pivots`)."""

from __future__ import annotations

import math
import time

import torch

from ._cross_axes import squeeze, unsqueeze
from ._cross_eval import BudgetExhausted, Evaluator
from ._cross_pivots import global_pivots, held_out_pivots, saturated, slice_pivots
from ._cross_tci import TCIState
from ._cross_valid import Validation, carriers, error_bound, is_sparse, stratified_indices
from .cross import CrossConfig, CrossInfo, CrossResult, StopReason
from .evaluate import eval_indices
from .grid import Grid
from .round import round as tt_round
from .tensor import TT

__all__ = ["Run", "stratified_indices"]

# A sweep that cut the validation error by less than this factor counts as weak: the next one
# starts with global pivots (error that the local searches do not see, e.g. sparse kinks).
_WEAK = 0.5


class Run:
    """One cross run: evaluation, validation, sweeps and stopping."""

    def __init__(self, fn, grid: Grid, cfg: CrossConfig, device, start, callback) -> None:
        self.full_grid, self.cfg, self.callback = grid, cfg, callback
        self.device, self.dtype = device, cfg.dtype
        self.t0 = time.perf_counter()
        self.gen = torch.Generator(device=device).manual_seed(cfg.seed)
        # Axes with a single node would lock the ranks of both neighbouring bonds (each bound by
        # the other): the interpolation runs on the other axes, and identity cores come back.
        keep = tuple(k for k, n in enumerate(grid.shape) if n > 1) or (0,)
        self.keep = keep
        self.grid = grid if len(keep) == grid.d else Grid(tuple(grid.axes[k] for k in keep))
        self.full_start = None if start is None else start.to(device, cfg.dtype).with_grid(grid)
        self.start = None if start is None else squeeze(self.full_start, keep, self.grid)
        self.ev = Evaluator(
            fn,
            grid,
            inputs=cfg.inputs,
            dtype=cfg.dtype,
            device=device,
            max_batch=cfg.max_batch,
            max_evaluations=cfg.max_evaluations,
            embed=None if len(keep) == grid.d else keep,
        )
        rtol = 1e2 * torch.finfo(cfg.dtype).eps
        self.state = TCIState(self.grid.shape, self.ev, self.gen, rtol)
        self.val: Validation | None = None
        self.history: list[tuple[int, int, float, int]] = []
        self.sweeps = 0
        self.cores: list[torch.Tensor] | None = None
        self.error = math.inf
        self.warm: str | None = None
        self.unchanged = StopReason.CONVERGED  # stop reason of an "unchanged" warm start
        self.checks = 0  # convergence checks run
        self.fails = 0  # of which disagreed on sparse error
        self.sparse = False  # a validation error above eps sat on few points
        self.check = (math.nan, math.nan, 0)  # (error, bound, points) of the last check

    # ----- bookkeeping ----------------------------------------------------------------------
    def _info(self, stop: StopReason | None, ranks: tuple[int, ...]) -> CrossInfo:
        ev = self.ev
        return CrossInfo(
            evaluations=ev.evaluations,
            sweeps=self.sweeps,
            ranks=ranks,
            seconds=time.perf_counter() - self.t0,
            error=self._reported(),
            stop_reason=stop,
            requests=ev.requests,
            fn_calls=ev.calls,
            fn_seconds=ev.seconds,
            history=tuple(self.history),
            warm=self.warm,
            slice_error=self.slice_error,
            check_error=self.check[0],
            check_bound=self.check[1],
            check_points=self.check[2],
            checks=self.checks,
        )

    def _measure(self) -> torch.Tensor:
        self.cores = self.state.cores()
        pred = self.val.predict(self.cores)
        self.error = self.val.error(pred)
        if self.error > self.cfg.eps and is_sparse(self.val.carriers, self.val.size):
            self.sparse = True  # error on few held-out points: the kind a small sample misses
        ranks = self.state.ranks()
        self.history.append((self.sweeps, self.ev.evaluations, self._reported(), max(ranks)))
        return pred

    def _finish(self, stop: StopReason) -> CrossResult:
        if self.cores is None:  # nothing built: budget ran out during set-up
            if self.start is not None:
                if self.val is not None:
                    self.error = self.val.error(self.val.predict(self.start.cores))
                return self._result(self.full_start, stop)
            zeros = [
                torch.zeros(1, n, 1, dtype=self.dtype, device=self.device)
                for n in self.full_grid.shape
            ]
            return self._result(TT(zeros, self.full_grid), stop)
        tt = TT(self.cores, self.grid)
        if self.cfg.round and tt.d > 1:
            tt = self._round(tt)
        return self._result(unsqueeze(tt, self.keep, self.full_grid), stop)

    def _reported(self) -> float:
        """The error reported in ``CrossInfo``: over the uniformly drawn validation points (the
        points a failed check added for their error steer the run, but would bias it)."""
        v = self.val
        if v is None or bool(v.uniform.all()):
            return self.error
        return v.uniform_error

    def _result(self, tt: TT, stop: StopReason) -> CrossResult:
        return CrossResult(tt, self._info(stop, tt.ranks))

    def _round(self, tt: TT) -> TT:
        limit = max(self.cfg.eps, self.error)
        factor = self.cfg.slice_factor
        slice_limit = math.inf if factor is None else max(factor * self.cfg.eps, self.slice_error)
        val = self.val
        before = val.slice_error, val.per_slice, val.uniform_error
        for frac in (0.5, 0.1, 0.0):
            cand = tt_round(tt, self.cfg.eps * frac, self.cfg.max_rank)
            err = self.val.error(self.val.predict(cand.cores))
            if err <= limit and self.val.slice_error <= slice_limit:
                self.error = err
                return cand
        val.slice_error, val.per_slice, val.uniform_error = before
        return tt

    @property
    def slice_error(self) -> float:
        """Worst one-node-slice RMS error on the validation set, relative to the RMS of f."""
        return self.val.slice_error if self.val is not None else math.inf

    def _effective(self) -> float:
        """The error the stopping rule compares with ``eps``: the relative error, or the worst
        slice's error over ``slice_factor``, whichever is larger."""
        if self.cfg.slice_factor is None:
            return self.error
        return max(self.error, self.slice_error / self.cfg.slice_factor)

    def _within(self, eps: float) -> bool:
        return self._effective() <= eps

    # ----- the run --------------------------------------------------------------------------
    def run(self) -> CrossResult:
        try:
            return self._run()
        except BudgetExhausted:
            if self.cores is not None:
                # the state is consistent (pivots are committed only after their evaluations)
                self._measure()
            # within eps on the validation set but not confirmed by a fresh check
            within = self.val is not None and self.cores is not None and self._within(self.cfg.eps)
            return self._finish(StopReason.UNCONFIRMED if within else StopReason.MAX_EVALUATIONS)

    def _confirm(self, cores: list[torch.Tensor], pred: torch.Tensor, tol: float) -> bool | None:
        """The convergence check: the TT ``cores`` on fresh points (see ``CrossConfig.n_check``).

        ``pred``: the TT's values on the validation set; ``tol``: the pivot threshold. If the
        check disagrees, its points of largest error above ``tol`` (at most ``n_validation``)
        join the validation set, which steers the sweeps (where to put pivots, when to check
        again); the check, not that set, is the judge.

        Returns:
            ``True`` (confirmed), ``False`` (not confirmed), or ``None`` (the budget cannot pay
            for the check; nothing was evaluated).
        """
        cfg, val = self.cfg, self.val
        if cfg.n_check == 0:
            return True
        spent = self.ev.evaluations
        m = cfg.n_check
        if self.sparse:  # the run has seen sparse error: a check in proportion to its cost
            m = max(m, math.ceil(cfg.check_share * spent))
        m <<= self.fails
        m = min(m, max(cfg.n_check, spent // 4))  # a check never costs more than a quarter
        fresh = not (self.sweeps == 0 and val.size >= m)
        if fresh:
            if cfg.max_evaluations is not None and spent + m > cfg.max_evaluations:
                return None
            idx = stratified_indices(self.grid.shape, m, self.gen)
            y = self.ev(idx)
            p = eval_indices(TT(cores), idx, max_batch=cfg.max_batch)
        else:
            # no decision has rested on the validation set yet (the TT is the start's or the
            # first pivots' interpolation): it is itself a fresh sample, and the check
            idx, y, p = val.idx[val.keep], val.y[val.keep], pred[val.keep]
            m = val.size
        est, bound = error_bound(p - y, y, scale=val.scale)
        self.checks += 1
        self.check = (est, bound, m)
        ok = est <= cfg.eps and bound <= cfg.check_margin * cfg.eps and self._within(cfg.eps)
        if ok:
            return True
        if is_sparse(carriers(p - y), m):
            # sparse error, seen at a few points: the next check looks at twice as many
            self.fails += 1
            self.sparse = True
        if fresh:
            err = (p - y).abs()
            worst = err.argsort(descending=True)[: cfg.n_validation]
            worst = worst[err[worst] > tol]
            val.extend(idx[worst], y[worst])
            self.error = val.error(torch.cat([pred, p[worst]]))
        return False

    def _setup(self) -> float | None:
        """Validation set and initial index sets. Returns the scale of f (None: f is zero)."""
        cfg, grid = self.cfg, self.grid
        n_val = cfg.n_validation
        if cfg.slice_factor is not None:
            n_val = max(n_val, cfg.slice_points * max(grid.shape))
        idx = stratified_indices(grid.shape, n_val, self.gen)
        self.val = Validation(idx, self.ev(idx), cfg.max_batch, grid.shape)
        y = self.val.y
        if self.start is not None and any(not bool(c.any()) for c in self.start.cores):
            self.start = None  # a zero start (e.g. a solver's V = 0) holds no pivot information
        if self.start is not None:
            start = self.start
            ps = eval_indices(start, idx, max_batch=cfg.max_batch)
            den = float(torch.linalg.vector_norm(y))
            self.val.scale = float(y.abs().max())
            self.error = float(torch.linalg.vector_norm(ps - y)) / den if den > 0 else math.inf
            self.val.error(ps)  # the slice errors of the start
            if self._within(cfg.eps) and start.max_rank <= cfg.max_rank:
                # within eps on the held-out points already: nothing to do if a check agrees
                tol = cfg.pivot_tol * cfg.eps * float(y.pow(2).mean().sqrt())
                ok = self._confirm(start.cores, ps, tol)
                if ok is not False:
                    self.warm = "unchanged"
                    self.history.append((0, self.ev.evaluations, self.error, start.max_rank))
                    self.unchanged = StopReason.CONVERGED if ok else StopReason.UNCONFIRMED
                    return None
            self.warm = "sets"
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
                self.error = 0.0
                return None
            seed = pool_idx[amax]
            self.state.set_point(seed)
            self.val.exclude(seed)
        self.state.evaluate_fibers()
        y = self.val.y
        seen = max(float(y.abs().max()), max(float(t.abs().max()) for t in self.state.T))
        self.val.scale = seen
        rms = float(torch.linalg.vector_norm(y)) / math.sqrt(y.numel())
        return rms if rms > 0 else seen

    def _run(self) -> CrossResult:
        cfg, state = self.cfg, self.state
        scale = self._setup()
        d = self.grid.d
        if self.warm == "unchanged":
            return self._result(self.full_start, self.unchanged)
        if scale is None:  # zero on every sample, twice: the zero tensor
            self.state.T = [
                torch.zeros(1, n, 1, dtype=self.dtype, device=self.device) for n in self.grid.shape
            ]
            self.cores = list(self.state.T)
            self.history.append((0, self.ev.evaluations, 0.0, 1))
            return self._finish(StopReason.CONVERGED)
        tol = cfg.pivot_tol * cfg.eps * scale
        # residuals below this are rounding noise of the interpolation; pivots there are junk
        floor = max(256 * torch.finfo(self.dtype).eps * self.val.scale, 1e-4 * cfg.eps * scale)
        check = math.inf if cfg.pivot_check is None else cfg.pivot_check * cfg.eps * scale
        blocks = [cfg.kick_rank] * (d + 1)
        forward = True
        prev = None
        changed = True
        refuted = False  # the last check disagreed and no sweep has run since
        while True:
            if changed:
                pred = self._measure()
            ranks = state.ranks()
            stop_cb = bool(self.callback(self._info(None, ranks))) if self.callback else False
            # A sweep that still found large residuals may have left sparse error that the
            # validation sample missed: then one more sweep must come back (nearly) empty.
            if not refuted and self._within(cfg.eps) and state.max_pivot <= check:
                ok = self._confirm(self.cores, pred, tol)
                if ok is None:
                    return self._finish(StopReason.UNCONFIRMED)
                if ok:
                    return self._finish(StopReason.CONVERGED)
                refuted = True
            if cfg.change_tol is not None and prev is not None and changed:
                now = pred[: prev.numel()]  # the validation set only grows (by checks)
                den = float(torch.linalg.vector_norm(now))
                change = float(torch.linalg.vector_norm(now - prev))
                if change / max(den, 1e-300) < cfg.change_tol:
                    return self._finish(self._unsure(StopReason.STALLED))
            prev = pred
            if stop_cb:
                return self._finish(StopReason.CALLBACK)
            if self.sweeps >= cfg.max_sweeps:
                return self._finish(self._unsure(StopReason.MAX_SWEEPS))
            state.max_pivot = 0.0
            added = 0
            h = self.history
            # only confirming: a light sweep (not after a check disagreed)
            checking = self._within(cfg.eps) and not refuted
            if refuted:  # pivots where the check saw error
                added += held_out_pivots(state, self.val, cfg, tol, cfg.max_block)
            if not checking and cfg.slice_factor is not None and self.error <= cfg.eps:
                # right on the whole but a slice is not: pivots through its worst fresh points
                # (while the global error binds, the local searches are the cheaper remedy)
                added += slice_pivots(state, self.val, self.grid, self.ev, self.gen, cfg, tol)
            weak = not changed or (len(h) >= 3 and h[-1][2] > _WEAK * h[-2][2])
            if weak and not checking and self.sweeps > 0:
                # the last sweep did little: look for error the local searches cannot see
                last = h[-1][1] - h[-2][1] if len(h) >= 2 else self.ev.evaluations
                added += global_pivots(state, self.val, self.grid, self.ev, self.gen, cfg, tol,
                                       last)
            bonds = range(1, d) if forward else range(d - 1, 0, -1)
            for b in bonds:
                k = state.visit(b, 1 if checking else blocks[b], tol, cfg.max_rank)
                added += k
                if k >= blocks[b]:
                    blocks[b] = min(2 * blocks[b], cfg.max_block)
                elif k == 0:
                    blocks[b] = max(cfg.kick_rank, blocks[b] // 2)
            self.sweeps += 1
            forward = not forward
            changed = added > 0
            if added == 0 and (refuted or not self._within(cfg.eps)):  # the error holds
                if all(saturated(state, b, cfg.max_rank) for b in range(1, d)):
                    return self._finish(self._unsure(StopReason.MAX_RANK))
                if tol <= floor:
                    capped = any(state.rank(b) >= cfg.max_rank for b in range(1, d))
                    stop = StopReason.MAX_RANK if capped else StopReason.STALLED
                    return self._finish(self._unsure(stop))
                # every residual seen is below tol but the error is not: look closer
                tol = max(floor, tol * min(0.25, max(0.02, cfg.eps / self._effective())))
            refuted = False

    def _unsure(self, stop: StopReason) -> StopReason:
        """``stop``, or ``UNCONFIRMED`` where the validation set is within eps (a check
        disagreed, or none could run before the run had to stop)."""
        return StopReason.UNCONFIRMED if self._within(self.cfg.eps) else stop
