"""The generic closed loop of any task: rollout of a feedback law on a task's DP problem, the
default evaluation protocol (seeded starts, success rate, episodes that left the domain) and
the default single episode (the states over time drawn to a PNG).

A task with its own protocol (the pusher: disturbances, tolerances, MuJoCo) sets
:attr:`~ttdp.systems.task.Task.evaluate` / :attr:`~ttdp.systems.task.Task.simulate`;
:func:`evaluate_task` and :func:`simulate_task` dispatch to them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import torch

from .._validate import check_int, check_tensor
from ..dp.problem import Problem
from .task import Evaluation, InitError, Task

__all__ = ["Episodes", "rollout", "uniform_starts", "grid_task", "evaluate", "evaluate_task",
           "simulate", "simulate_task"]

PolicyFn = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class Episodes:
    """Closed-loop episodes.

    Attributes:
        states: ``(T + 1, N, d_s)`` float; an episode's state stays frozen after it exits.
        actions: ``(T, N, d_a)`` float (repeated last action after an exit).
        exit_step: ``(N,)`` long, the step whose next state left the domain (``-1``: stayed).
    """

    states: torch.Tensor
    actions: torch.Tensor
    exit_step: torch.Tensor

    @property
    def left_domain(self) -> torch.Tensor:
        """``(N,)`` bool."""
        return self.exit_step >= 0


def rollout(problem: Problem, policy: PolicyFn, x0: torch.Tensor, steps: int) -> Episodes:
    """``x_{t+1} = problem.step(x_t, policy(x_t))`` for ``steps`` steps.

    An episode ends (its state is frozen) at the first next state that ``problem.exits`` marks.

    Args:
        problem: the task's DP problem (natural state order).
        policy: ``(N, d_s) -> (N, d_a)``.
        x0: ``(N, d_s)`` float starts.
        steps: number of steps ``T >= 0``.

    Returns:
        :class:`Episodes` (dtype and device of ``x0``).
    """
    x = check_tensor("x0", x0, (None, problem.n_state), floating=True, finite=True)
    check_int("steps", steps, minimum=0)
    exit_step = torch.full((x.shape[0],), -1, dtype=torch.long, device=x.device)
    xs, us = [x], []
    for t in range(steps):
        u = policy(x)
        x1 = problem.checked_step(x, u)
        alive = exit_step < 0
        if problem.exits is not None:
            out = problem.exits(x1) & alive
            exit_step = torch.where(out, torch.full_like(exit_step, t), exit_step)
            alive = alive & ~out
        x = torch.where(alive[:, None], x1, x)
        xs.append(x)
        us.append(u)
    actions = (torch.stack(us) if us else x.new_zeros(0, x.shape[0], problem.n_action))
    return Episodes(torch.stack(xs), actions, exit_step)


def uniform_starts(problem: Problem, n: int, seed: int) -> torch.Tensor:
    """``(n, d_s)`` float64 starts drawn uniformly over the state grid's extent (continuous
    axes uniform on ``[lo, hi]``, discrete axes uniform over their choices), seeded."""
    check_int("n", n, minimum=1)
    return problem.state_grid.random_points(n, torch.Generator().manual_seed(int(seed)))


def grid_task(
    name: str,
    presets: Mapping[str, Any],
    make_problem: Callable[[Any], Problem],
    success: Callable[[torch.Tensor, Any], torch.Tensor],
    *,
    seed: int,
    description: str,
    keep: Callable[[torch.Tensor, Any], torch.Tensor] | None = None,
    default_preset: str = "tiny",
) -> Task:
    """A task with the generic protocol: starts uniform over the state grid's extent, episodes
    as long as the preset's ``horizon`` [s].

    Args:
        name, presets, make_problem, success, description: as in :class:`Task`.
        seed: fixed seed of the starts (``initial_states(..., seed=None)``).
        keep: optional ``(states (M, d_s), preset) -> (M,) bool`` of admissible starts (e.g.
            outside an obstacle); starts are drawn 4x over and the first ``n`` kept.
        default_preset: the preset ``ttdp train NAME`` uses.
    """

    def starts(preset: Any, which: str, n: int, s: int | None) -> torch.Tensor:
        problem = make_problem(preset)
        s = seed if s is None else s
        if keep is None:
            return uniform_starts(problem, n, s)
        x = uniform_starts(problem, 4 * n, s)
        x = x[keep(x, preset)]
        if x.shape[0] < n:
            raise ValueError(f"argument 'n': task {name!r} found only {x.shape[0]} admissible "
                             f"starts of {4 * n} drawn, fewer than {n}")
        return x[:n]

    return Task(name=name, presets=presets, default_preset=default_preset,
                make_problem=make_problem, initial_states=starts, success=success,
                horizon=lambda preset: preset.horizon, description=description)


def evaluate(task: Task, policy: PolicyFn, preset: Any, *, episodes: int, which: str,
             seed: int | None) -> Evaluation:
    """The generic protocol: ``episodes`` seeded starts of ``task``, each run for the preset's
    horizon; success by ``task.success`` on the trajectory.

    Returns:
        :class:`~ttdp.systems.task.Evaluation` with success and left-domain rates.
    """
    problem = task.make_problem(preset)
    x0 = task.initial_states(preset, which, episodes, seed)
    steps = max(1, int(round(task.horizon(preset) / problem.dt)))
    ep = rollout(problem, policy, x0, steps)
    ok = task.success(ep.states, preset.params) & ~ep.left_domain
    n = int(x0.shape[0])
    rate = float(ok.double().mean())
    left = float(ep.left_domain.double().mean())
    metrics = {"n": n, "success_rate": rate, "strict_success_rate": rate,
               "left_domain_rate": left, "episodes_left_domain": int(ep.left_domain.sum()),
               "steps": steps}
    lines = (f"  success: {100 * rate:.1f}%",
             f"  left the domain: {metrics['episodes_left_domain']} episodes",
             f"  episode length: {steps} steps ({steps * problem.dt:g} s)")
    return Evaluation(n, rate, rate, left, metrics, lines)


def evaluate_task(task: Task, policy: PolicyFn, preset: Any, *, episodes: int,
                  which: str | None = None, seed: int | None = None,
                  **options: Any) -> Evaluation:
    """Closed-loop evaluation of ``policy`` on ``task``: the task's own protocol if it has one,
    else :func:`evaluate`.

    Args:
        task: the registered task. policy: ``(N, d_s) -> (N, d_a)``.
        preset: the training preset.
        episodes: number of seeded starts.
        which: initial-state set (default: the task's first).
        seed: generator seed (``None``: the set's fixed seed).
        **options: task-specific options (refused by the generic protocol).

    Raises:
        ValueError: unknown set, or options the task does not take.
    """
    which = task.initial_sets[0] if which is None else which
    if which not in task.initial_sets:
        raise ValueError(f"argument 'which': task {task.name!r} has initial-state sets "
                         f"{list(task.initial_sets)}, got {which!r}")
    if task.evaluate is not None:
        return task.evaluate(policy, preset, episodes=episodes, which=which, seed=seed,
                             **options)
    if options:
        raise ValueError(f"task {task.name!r} takes no evaluation options, got {sorted(options)}")
    return evaluate(task, policy, preset, episodes=episodes, which=which, seed=seed)


def simulate(task: Task, policy: PolicyFn, preset: Any, init: tuple[float, ...], *,
             seconds: float, gif: str | None = None, png: str | None = None) -> dict[str, Any]:
    """One episode from the full state ``init``; ``png``: the states over time
    (:func:`ttdp.viz.plot_states`). See :class:`~ttdp.systems.task.SimulateFn`.

    Raises:
        InitError: ``init`` is not ``d_s`` finite numbers. ValueError: a ``gif`` was asked for
            (the generic episode has no animation).
    """
    problem = task.make_problem(preset)
    names = problem.state_grid.names
    if len(init) != problem.n_state or not all(math.isfinite(float(v)) for v in init):
        raise InitError(f"argument 'init': task {task.name!r} expects {problem.n_state} finite "
                        f"numbers ({', '.join(names)}), got {list(init)}")
    if gif is not None:
        raise ValueError(f"task {task.name!r} has no animation; use --png")
    steps = max(1, int(round(seconds / problem.dt)))
    x0 = torch.tensor([list(init)], dtype=torch.float64)
    ep = rollout(problem, policy, x0, steps)
    ok = bool((task.success(ep.states, preset.params) & ~ep.left_domain)[0])
    final = [float(v) for v in ep.states[-1, 0]]
    out: dict[str, Any] = {"final_state": final, "success": ok,
                           "left_domain": bool(ep.left_domain[0]), "steps": steps}
    if png:
        from ..viz import plot_states

        plot_states(ep.states[:, 0], names, problem.dt, path=png,
                    title=f"{task.name}: start {tuple(round(float(v), 3) for v in init)}")
        out["png"] = png
    state = ", ".join(f"{n} {v:.4g}" for n, v in zip(names, final, strict=True))
    out["summary"] = f"final state: {state}; success {ok}"
    return out


def simulate_task(task: Task, policy: PolicyFn, preset: Any, init: tuple[float, ...], *,
                  seconds: float, gif: str | None = None, png: str | None = None,
                  **options: Any) -> dict[str, Any]:
    """One episode of ``task``: the task's own :attr:`~ttdp.systems.task.Task.simulate` if it
    has one, else :func:`simulate` (which takes no options)."""
    if task.simulate is not None:
        return task.simulate(policy, preset, init, seconds=seconds, gif=gif, png=png, **options)
    if options:
        raise ValueError(f"task {task.name!r} takes no simulate options, got {sorted(options)}")
    return simulate(task, policy, preset, init, seconds=seconds, gif=gif, png=png)
