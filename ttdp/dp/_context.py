"""The per-run context of the solver and the functions its crosses sample: the checked model
calls in TT order, the reward (``A^0``) and the policy rows ``pi^k(s)`` with their backup terms
(see :mod:`ttdp.dp.solver` for the algorithm)."""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import torch

from ..optim import argmax, prepare, top_actions
from ..tt.evaluate import eval_points
from ..tt.tensor import TT
from ..tt.warm import warm_cross
from ._cache import RowCache, flat_index
from .config import SolverConfig
from .problem import Problem, ProblemError

__all__ = ["Context", "Fit", "Clock", "reward_fn", "policy_rows_fn", "MAX_CACHE_STATES"]

# Flat state indices must fit in int64 for the policy cache.
MAX_CACHE_STATES = 2**62


class Context:
    """Grids, device, dtype and the checked model calls of one run (TT order inside)."""

    def __init__(self, problem: Problem, cfg: SolverConfig) -> None:
        self.problem = problem
        self.cfg = cfg
        self.device = torch.device(cfg.device) if cfg.device is not None else torch.device("cpu")
        self.dtype = cfg.dtype
        self.grid_s = problem.tt_state_grid
        self.grid_a = problem.tt_action_grid
        self.grid_sa = problem.tt_joint_grid
        self.n = problem.n_state
        self.m = problem.n_action
        self.scale = cfg.reward_scaling.factor(problem.dt)
        self.gamma = problem.gamma
        n_states = 1
        for k in self.grid_s.shape:
            n_states *= k
        self.cacheable = cfg.cache_policy and n_states < MAX_CACHE_STATES
        names = self.grid_s.names
        for name in cfg.value_smoothing:
            if name not in names:
                raise ValueError(f"argument 'value_smoothing': '{name}' is not a state axis of "
                                 f"problem '{problem.name}' (its axes: {', '.join(names)})")
            ax = self.grid_s[names.index(name)]
            if ax.is_discrete or len(ax.nodes) < 3:
                raise ValueError(f"argument 'value_smoothing': state axis '{name}' must be "
                                 "continuous with at least 3 nodes to be smoothed")
        # axis (TT order) -> filter passes: a name listed twice is filtered twice
        self.smooth_axes = {names.index(n): cfg.value_smoothing.count(n)
                            for n in dict.fromkeys(cfg.value_smoothing)}

    def model(
        self, s_tt: torch.Tensor, a_tt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Backup terms ``(base (N,), next (N, n))`` in TT order: the Bellman target of
        ``(s, a)`` is ``base + gamma * V(next)`` (see :meth:`Problem.backup_terms`)."""
        p = self.problem
        s, a = p.states_from_tt(s_tt), p.actions_from_tt(a_tt)
        base, s1 = p.backup_terms(s, a, self.scale)
        if base.dtype != s_tt.dtype or s1.dtype != s_tt.dtype:
            raise ProblemError(
                f"problem '{p.name}': step/reward must keep the input dtype {s_tt.dtype}, got "
                f"{s1.dtype} / {base.dtype}"
            )
        return base, p.states_to_tt(s1)

    def value_at(self, v: TT, s_tt: torch.Tensor) -> torch.Tensor:
        return eval_points(v, s_tt, out_of_range="clamp", max_batch=self.cfg.max_batch)

    def cross(self, fn, grid, *, part: str, seed: int, start: TT | None) -> Fit:
        """TT-Cross of ``fn`` on ``grid`` with the settings of ``part`` (``"value"`` or
        ``"advantage"``), warm-started from ``start`` by the rules of :mod:`ttdp.tt.warm`."""
        w = warm_cross(fn, grid, self.cfg.cross_config(part, seed), start, self.cfg.warm)
        info = w.result.info
        stop = info.stop_reason.value if info.stop_reason is not None else None
        return Fit(w.result.tt.with_grid(grid), w.evaluations, w.sweeps, float(info.error),
                    info.warm == "unchanged", stop)


class Fit(NamedTuple):
    """A cross result with the work it took (both attempts if it was retried)."""

    tt: TT
    evaluations: int
    sweeps: int
    error: float
    unchanged: bool = False  # the start was within eps of f and came back as it was
    stop: str | None = None  # the kept cross's StopReason value


class Clock:
    """Per-phase counters of one iteration."""

    def __init__(self) -> None:
        self.seconds = {"policy": 0.0, "value": 0.0, "advantage": 0.0}
        self.evals = {"policy": 0, "value": 0, "advantage": 0}


def reward_fn(ctx: Context):
    """``A^0``: the backup with ``V = 0`` (the scaled reward, plus exit values)."""

    def fn(x: torch.Tensor) -> torch.Tensor:
        base, _ = ctx.model(x[:, : ctx.n], x[:, ctx.n :])
        return base

    return fn


def policy_rows_fn(ctx: Context, a_prev: TT, v_prev: TT, seed: int, clock: Clock):
    """``states (N, n) TT order -> (N, m + 1 + n)``: action, backup base, next state."""
    ttgo = dataclasses.replace(ctx.cfg.ttgo, seed=seed)
    width = ctx.m + 1 + ctx.n
    cache = RowCache(width, dtype=ctx.dtype, device=ctx.device) if ctx.cacheable else None
    prepared = []  # TTGO tables of A^{k-1}, built on first use and shared by all value crosses
    c = ctx.cfg.lookahead

    def compute(s_tt: torch.Tensor) -> torch.Tensor:
        t0 = time.perf_counter()
        if not prepared:
            prepared.append(prepare(a_prev, ctx.n, ttgo))
        if c == 1:
            acts = argmax(prepared[0], s_tt).actions.to(dtype=ctx.dtype, device=ctx.device)
            clock.seconds["policy"] += time.perf_counter() - t0
            clock.evals["policy"] += s_tt.shape[0]
            base, s1 = ctx.model(s_tt, acts)
            return torch.cat([acts, base.unsqueeze(1), s1], dim=1)
        cand = top_actions(prepared[0], s_tt, c).actions.to(dtype=ctx.dtype, device=ctx.device)
        n, cc = cand.shape[:2]
        base, s1 = ctx.model(s_tt.repeat_interleave(cc, 0), cand.reshape(n * cc, ctx.m))
        q = (base + ctx.gamma * ctx.value_at(v_prev, s1)).reshape(n, cc)
        pick = q.argmax(dim=1) + torch.arange(n, device=q.device) * cc
        clock.seconds["policy"] += time.perf_counter() - t0
        clock.evals["policy"] += n * cc
        return torch.cat([cand.reshape(n * cc, ctx.m)[pick], base[pick].unsqueeze(1), s1[pick]],
                         dim=1)

    def rows(s_tt: torch.Tensor) -> torch.Tensor:
        if cache is None:
            return compute(s_tt)
        keys = flat_index(ctx.grid_s.nearest_indices(s_tt), ctx.grid_s.shape)
        return cache.get_or_compute(keys, lambda mask: compute(s_tt[mask]))

    return rows
