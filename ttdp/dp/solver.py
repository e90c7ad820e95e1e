"""The solver: approximate policy iteration with TT-Cross and TTGO (Algorithm 1 of the paper).

Each iteration ``k``:

1. policy: ``pi^k(s) = argmax_a A^{k-1}(s, a)`` by TTGO, evaluated lazily at the states the
   value crosses ask for (once per grid state and iteration); with ``config.lookahead = c > 1``
   the best of TTGO's ``c`` candidates by the one-step backup under ``V^{k-1}``;
2. value: ``n_v`` updates ``V_j = cross(R(s, pi^k(s)) + gamma V_{j-1}(f(s, pi^k(s))))``, each
   warm-started from ``V_{j-1}``;
3. advantage: ``A_hat(s, a) = R(s, a) + gamma V^k(f(s, a)) - V^k(s)`` by cross on the joint
   grid, then ``A^k = round(alpha A_hat + (1 - alpha) A^{k-1})``;
4. ``delta = ||V^k - V^{k-1}|| / ||V^{k-1}||`` (or, when the first value cross found its start
   within eps of the target and returned it unchanged, the relative change it measured on its
   held-out points, so that a skipped update never reads as convergence); stop once
   ``delta <= delta_max`` (the paper's
   pseudocode writes the loop condition backwards), at ``max_iterations``, or when the
   callback returns True.

Value lookups at next states go through ``problem.project`` and multilinear interpolation
with clamping. All randomness comes from one ``torch.Generator`` seeded with ``config.seed``
whose state is checkpointed, so a resumed run reproduces the uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from typing import NamedTuple

import torch

from .._io import PathLike
from ..optim import argmax, prepare, top_actions
from ..tt.create import zeros
from ..tt.cross import StopReason
from ..tt.evaluate import eval_points
from ..tt.ops import mean, norm
from ..tt.round import round as tt_round
from ..tt.tensor import TT
from ..tt.warm import warm_cross
from ._cache import RowCache, flat_index
from .checkpoint import Checkpoint, check_compatible, load_checkpoint, save_checkpoint
from .config import SolverConfig
from .history import IterationRecord, SolveStop
from .problem import Problem, ProblemError
from .solution import Solution

__all__ = ["solve", "Callback", "CrossAccuracyWarning"]

Callback = Callable[[IterationRecord], "bool | None"]
_SEED_HIGH = 2**31 - 1
# Flat state indices must fit in int64 for the policy cache.
_MAX_CACHE_STATES = 2**62
# A cross whose validation error exceeds this multiple of its eps did not converge; the iterates
# built on it are unreliable (measured: cart-pole at its rank caps drifts to a 100 % wrong V).
_ACCURACY_FACTOR = 10.0


class CrossAccuracyWarning(UserWarning):
    """A value or advantage cross stayed far above its target accuracy (usually a rank cap)."""


def _check_accuracy(
    cfg: SolverConfig, history: list[IterationRecord], warned: set[str], final: bool
) -> None:
    """Warn once per phase when a cross's validation error stays far above its eps.

    During the run only a miss that persists for 3 iterations counts (a cold first iteration
    can miss and recover); at the end the last iteration alone decides, as it made the result.
    """
    span = 1 if final else 3
    recent = history[-span:]
    if len(recent) < span:
        return
    last = recent[-1]
    phases = (("value", "v", cfg.value, max(last.ranks_v), last.stop_v),
              ("advantage", "a", cfg.advantage, max(last.ranks_a), last.stop_a))
    for phase, suffix, cc, rank, stop in phases:
        errs = [getattr(r, f"cross_error_{suffix}") for r in recent]
        # NaN (no cross that phase) compares False, so it never warns.
        if phase in warned or not all(e > _ACCURACY_FACTOR * cc.eps for e in errs):
            continue
        warned.add(phase)
        # the cross says why it stopped; records written before it did fall back to the rank
        binds = stop == StopReason.MAX_RANK.value or (stop is None and rank >= cc.max_rank)
        hint = (f"the rank cap binds: raise {phase}.max_rank" if binds
                else f"raise {phase}.max_sweeps or {phase}.max_rank")
        warnings.warn(
            f"iteration {last.iteration}: the {phase} cross ended with a validation error of "
            f"{errs[-1]:.2e} (stop reason {stop}), above {_ACCURACY_FACTOR:g} x {phase}.eps = "
            f"{cc.eps:g} (rank {rank}, cap {cc.max_rank}); {hint}. The solution may be far "
            "from the exact one.",
            CrossAccuracyWarning, stacklevel=3,
        )


class _Context:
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
        self.cacheable = cfg.cache_policy and n_states < _MAX_CACHE_STATES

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

    def cross(self, fn, grid, *, part: str, seed: int, start: TT | None) -> _Fit:
        """TT-Cross of ``fn`` on ``grid`` with the settings of ``part`` (``"value"`` or
        ``"advantage"``), warm-started from ``start`` by the rules of :mod:`ttdp.tt.warm`."""
        w = warm_cross(fn, grid, self.cfg.cross_config(part, seed), start, self.cfg.warm)
        info = w.result.info
        stop = info.stop_reason.value if info.stop_reason is not None else None
        return _Fit(w.result.tt.with_grid(grid), w.evaluations, w.sweeps, float(info.error),
                    info.warm == "unchanged", stop)


class _Fit(NamedTuple):
    """A cross result with the work it took (both attempts if it was retried)."""

    tt: TT
    evaluations: int
    sweeps: int
    error: float
    unchanged: bool = False  # the start was within eps of f and came back as it was
    stop: str | None = None  # the kept cross's StopReason value


class _Clock:
    """Per-phase counters of one iteration."""

    def __init__(self) -> None:
        self.seconds = {"policy": 0.0, "value": 0.0, "advantage": 0.0}
        self.evals = {"policy": 0, "value": 0, "advantage": 0}


def _reward_fn(ctx: _Context):
    """``A^0``: the backup with ``V = 0`` (the scaled reward, plus exit values)."""

    def fn(x: torch.Tensor) -> torch.Tensor:
        base, _ = ctx.model(x[:, : ctx.n], x[:, ctx.n :])
        return base

    return fn


def _policy_fn(ctx: _Context, a_prev: TT, v_prev: TT, seed: int, clock: _Clock):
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


def _iteration(
    ctx: _Context, v_prev: TT, a_prev: TT, k: int, rng: torch.Generator
) -> tuple[TT, TT, IterationRecord]:
    cfg = ctx.cfg
    t_start = time.perf_counter()
    seeds = torch.randint(0, _SEED_HIGH, (cfg.n_v + 2,), generator=rng).tolist()
    clock = _Clock()
    policy_rows = _policy_fn(ctx, a_prev, v_prev, seeds[0], clock)

    # Value updates under the fixed policy pi^k.
    t0 = time.perf_counter()
    v = v_prev
    err_v, sweeps_v, stop_v = float("nan"), 0, None
    # A value cross whose start is already within eps of the Bellman target returns the start
    # unchanged; then ||V^k - V^{k-1}|| = 0 says nothing, and the change measured on its
    # held-out points (its validation error) stands for delta instead.
    skipped_change = 0.0
    for j in range(cfg.n_v):
        v_old = v

        def bellman(x: torch.Tensor, v_old: TT = v_old) -> torch.Tensor:
            rows = policy_rows(x)
            base, s1 = rows[:, ctx.m], rows[:, ctx.m + 1 :]
            return base + ctx.gamma * ctx.value_at(v_old, s1)

        fit = ctx.cross(bellman, ctx.grid_s, part="value", seed=seeds[1 + j], start=v_old)
        if fit.unchanged and j == 0:
            skipped_change = fit.error
        v = fit.tt
        clock.evals["value"] += fit.evaluations
        err_v, stop_v = fit.error, fit.stop
        sweeps_v += fit.sweeps
    clock.seconds["value"] = time.perf_counter() - t0 - clock.seconds["policy"]

    # Advantage of every (state, action) pair under V^k.
    t0 = time.perf_counter()

    def advantage(x: torch.Tensor) -> torch.Tensor:
        s_tt, a_tt = x[:, : ctx.n], x[:, ctx.n :]
        base, s1 = ctx.model(s_tt, a_tt)
        return base + ctx.gamma * ctx.value_at(v, s1) - ctx.value_at(v, s_tt)

    fit_a = ctx.cross(advantage, ctx.grid_sa, part="advantage", seed=seeds[-1], start=a_prev)
    a_hat = fit_a.tt
    clock.evals["advantage"] = fit_a.evaluations
    if cfg.alpha < 1.0:
        a = tt_round(a_hat * cfg.alpha + a_prev * (1.0 - cfg.alpha), cfg.advantage.eps,
                     max_rank=cfg.advantage.max_rank).with_grid(ctx.grid_sa)
    else:
        a = a_hat
    clock.seconds["advantage"] = time.perf_counter() - t0

    nv_prev = float(norm(v_prev))
    delta = float(norm(v - v_prev)) / nv_prev if nv_prev > 0 else float("inf")
    delta = max(delta, skipped_change)
    rec = IterationRecord(
        iteration=k,
        delta=delta,
        ranks_v=tuple(v.ranks),
        ranks_a=tuple(a.ranks),
        evaluations=dict(clock.evals),
        seconds=dict(clock.seconds),
        total_seconds=time.perf_counter() - t_start,
        value_mean=float(mean(v)),
        cross_error_v=err_v,
        cross_error_a=fit_a.error,
        sweeps_v=sweeps_v,
        sweeps_a=fit_a.sweeps,
        stop_v=stop_v,
        stop_a=fit_a.stop,
    )
    return v, a, rec


def _check_initial(name: str, tt: TT | None, grid, ctx: _Context) -> TT | None:
    if tt is None:
        return None
    if not isinstance(tt, TT):
        raise TypeError(f"argument '{name}': expected a TT or None, got {type(tt).__name__}")
    if tt.shape != grid.shape:
        raise ValueError(
            f"argument '{name}': expected a TT of shape {grid.shape} (TT order), got {tt.shape}"
        )
    return tt.to(device=ctx.device, dtype=ctx.dtype).with_grid(grid)


def solve(
    problem: Problem,
    config: SolverConfig | None = None,
    callback: Callback | None = None,
    resume: PathLike | Checkpoint | None = None,
    *,
    checkpoint: PathLike | None = None,
    initial_v: TT | None = None,
    initial_a: TT | None = None,
) -> Solution:
    """Solve a control problem by TT approximate policy iteration (Algorithm 1).

    Args:
        problem: the :class:`Problem`.
        config: :class:`SolverConfig` (defaults if ``None``).
        callback: called after every iteration with its :class:`IterationRecord`; returning
            True stops the run (stop reason ``CALLBACK``).
        resume: a checkpoint file (or loaded :class:`Checkpoint`) to continue from; it must
            come from the same problem and a config that differs at most in
            ``RESUME_FREE_FIELDS``.
        checkpoint: file written atomically after every iteration (and once after the
            initial ``A^0``).
        initial_v: optional ``V^0`` on the state grid in TT order (default 0).
        initial_a: optional ``A^0`` on the state + action grid in TT order (default
            ``cross(R)``).

    Returns:
        :class:`Solution` with the final ``V``, ``A``, history and stop reason.

    Warns:
        CrossAccuracyWarning: once per phase, when a value or advantage cross keeps a
            validation error above 10 x its eps for 3 iterations, or in the last iteration
            (typically a binding rank cap).

    Raises:
        ProblemMismatch, ConfigMismatch: ``resume`` belongs to another problem or config.
        CheckpointError: ``resume`` is unreadable. NonFiniteError: the model gave NaN/inf.
    """
    cfg = config if config is not None else SolverConfig()
    if not isinstance(problem, Problem):
        raise TypeError(f"argument 'problem': expected a Problem, got {type(problem).__name__}")
    if not isinstance(cfg, SolverConfig):
        raise TypeError(f"argument 'config': expected a SolverConfig, got {type(cfg).__name__}")
    if callback is not None and not callable(callback):
        raise TypeError("argument 'callback': expected a callable or None")
    ctx = _Context(problem, cfg)
    rng = torch.Generator()
    if resume is not None:
        if initial_v is not None or initial_a is not None:
            raise ValueError("arguments 'initial_v'/'initial_a' cannot be combined with 'resume'")
        ck = resume if isinstance(resume, Checkpoint) else load_checkpoint(resume)
        check_compatible(ck, problem, cfg)
        v = ck.V.to(device=ctx.device, dtype=ctx.dtype).with_grid(ctx.grid_s)
        a = ck.A.to(device=ctx.device, dtype=ctx.dtype).with_grid(ctx.grid_sa)
        history = list(ck.history)
        k = ck.iteration
        if ck.rng_state is None:
            raise ValueError("argument 'resume': the checkpoint has no RNG state")
        rng.set_state(ck.rng_state)
    else:
        rng.manual_seed(cfg.seed)
        history = []
        k = 0
        v = _check_initial("initial_v", initial_v, ctx.grid_s, ctx)
        if v is None:
            v = zeros(ctx.grid_s, device=ctx.device, dtype=ctx.dtype)
        a = _check_initial("initial_a", initial_a, ctx.grid_sa, ctx)
        if a is None:
            seed0 = int(torch.randint(0, _SEED_HIGH, (1,), generator=rng))
            a = ctx.cross(_reward_fn(ctx), ctx.grid_sa, part="advantage", seed=seed0,
                          start=None).tt
        if checkpoint is not None:
            save_checkpoint(_ckpt(problem, cfg, k, v, a, history, rng, None), checkpoint)

    stop = None
    warned: set[str] = set()
    while stop is None:
        if history and history[-1].delta <= cfg.delta_max:
            stop = SolveStop.CONVERGED
            break
        if k >= cfg.max_iterations:
            stop = SolveStop.MAX_ITERATIONS
            break
        k += 1
        v, a, rec = _iteration(ctx, v, a, k, rng)
        history.append(rec)
        _check_accuracy(cfg, history, warned, final=False)
        if checkpoint is not None:
            t0 = time.perf_counter()
            save_checkpoint(_ckpt(problem, cfg, k, v, a, history, rng, None), checkpoint)
            secs = dict(rec.seconds, checkpoint=time.perf_counter() - t0)
            rec = dataclasses.replace(rec, seconds=secs,
                                      total_seconds=rec.total_seconds + secs["checkpoint"])
            history[-1] = rec
        if callback is not None and callback(rec):
            stop = SolveStop.CALLBACK
    _check_accuracy(cfg, history, warned, final=True)
    if checkpoint is not None:
        save_checkpoint(_ckpt(problem, cfg, k, v, a, history, rng, stop), checkpoint)
    return Solution(
        V=v, A=a, problem=problem.identity(), fingerprint=problem.fingerprint, config=cfg,
        history=history, stop_reason=stop, iterations=k, rng_state=rng.get_state(),
    )


def _ckpt(problem, cfg, k, v, a, history, rng, stop) -> Checkpoint:
    return Checkpoint(
        iteration=k, V=v, A=a, config=cfg.to_dict(), problem=problem.identity(),
        fingerprint=problem.fingerprint, history=list(history), rng_state=rng.get_state(),
        stop_reason=stop,
    )
