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

import torch

from .._io import PathLike
from ..tt.create import zeros
from ..tt.cross import StopReason
from ..tt.ops import mean, norm
from ..tt.round import round as tt_round
from ..tt.smooth import smooth
from ..tt.tensor import TT
from ._context import Clock, Context, policy_rows_fn, reward_fn
from .checkpoint import Checkpoint, check_compatible, load_checkpoint, save_checkpoint
from .config import SolverConfig
from .history import IterationRecord, SolveStop
from .problem import Problem
from .solution import Solution

__all__ = ["solve", "Callback", "CrossAccuracyWarning"]

Callback = Callable[[IterationRecord], "bool | None"]
_SEED_HIGH = 2**31 - 1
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


def _iteration(
    ctx: Context, v_prev: TT, a_prev: TT, k: int, rng: torch.Generator
) -> tuple[TT, TT, IterationRecord]:
    cfg = ctx.cfg
    t_start = time.perf_counter()
    seeds = torch.randint(0, _SEED_HIGH, (cfg.n_v + 2,), generator=rng).tolist()
    clock = Clock()
    policy_rows = policy_rows_fn(ctx, a_prev, v_prev, seeds[0], clock)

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
        # An unchanged start was smoothed when it was made; smoothing it again would compound.
        v = fit.tt
        if ctx.smooth_axes and not fit.unchanged:
            v = smooth(v, ctx.smooth_axes)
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


def _check_initial(name: str, tt: TT | None, grid, ctx: Context) -> TT | None:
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
    ctx = Context(problem, cfg)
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
            a = ctx.cross(reward_fn(ctx), ctx.grid_sa, part="advantage", seed=seed0,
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
        rng_before = rng.get_state()
        v_new, a_new, rec = _iteration(ctx, v, a, k + 1, rng)
        if cfg.stop_on_inaccurate is not None and _inaccurate(cfg, rec):
            # Keep iteration k (and the RNG state after it, so a resume repeats k + 1);
            # the failed record is reported through the warning, not kept in the history.
            rng.set_state(rng_before)
            stop = SolveStop.INACCURATE
            warnings.warn(
                f"iteration {k + 1}: a cross ended far above its eps (value error "
                f"{rec.cross_error_v:.2e}, advantage error {rec.cross_error_a:.2e}, ranks "
                f"{max(rec.ranks_v)} / {max(rec.ranks_a)}); stopping with iteration {k}'s "
                f"solution (stop_on_inaccurate {cfg.stop_on_inaccurate:g})",
                CrossAccuracyWarning, stacklevel=2,
            )
            break
        k += 1
        v, a = v_new, a_new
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


def _inaccurate(cfg: SolverConfig, rec: IterationRecord) -> bool:
    """A cross of this iteration ended above ``stop_on_inaccurate`` x its eps (NaN: none)."""
    c = cfg.stop_on_inaccurate
    return rec.cross_error_v > c * cfg.value.eps or rec.cross_error_a > c * cfg.advantage.eps


def _ckpt(problem, cfg, k, v, a, history, rng, stop) -> Checkpoint:
    return Checkpoint(
        iteration=k, V=v, A=a, config=cfg.to_dict(), problem=problem.identity(),
        fingerprint=problem.fingerprint, history=list(history), rng_state=rng.get_state(),
        stop_reason=stop,
    )
