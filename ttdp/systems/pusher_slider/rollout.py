"""Batched closed-loop rollouts of the pusher-slider, with domain exit and disturbance scenario.

Episodes run in parallel over the batch axis; the loop runs over time only. An episode whose
block centre leaves the domain stops there (failure, spec section 8); its state is frozen.
The simulator that advances the episodes is pluggable (:class:`Simulator`): the quasi-static
model by default, or another engine such as :class:`ttdp.sim.mujoco.MujocoSimulator`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import torch

from ..._validate import check_int, check_positive
from .dynamics import (
    ACTION_DIM,
    check_actions,
    check_states,
    disturb,
    step_with_mode,
)
from .metrics import PRIMARY, EpisodeMetrics, SuccessCriterion, in_domain, in_tolerance, summarize
from .params import PusherSliderParams
from .reward import is_switch, reward
from .task import DISCOUNT

__all__ = [
    "Policy",
    "Simulator",
    "AnalyticSimulator",
    "DisturbanceScenario",
    "PAPER_DISTURBANCE",
    "RolloutResult",
    "rollout",
    "episode_steps",
    "MAX_EPISODE_SECONDS",
]

Policy = Callable[[torch.Tensor], torch.Tensor]
"""``policy(states (N, 6)) -> actions (N, 3)`` with ``[v_n, v_t, c_n]``."""


MAX_EPISODE_SECONDS = 3600.0
"""Longest episode :func:`episode_steps` accepts [s]: a recorded hour at dt = 0.025 s is
144,000 states per episode; far longer requests are almost always unit mistakes."""


def episode_steps(params: PusherSliderParams, seconds: float = 50.0) -> int:
    """Steps of an evaluation episode: ``round(seconds / dt)`` (2000 at 0.025 s).

    Args:
        params: model parameters (``dt``).
        seconds: episode length [s], finite, in ``(0, MAX_EPISODE_SECONDS]``.

    Raises:
        ValueError: ``seconds`` is not a finite number in that range.
    """
    v = check_positive("seconds", seconds)
    if v > MAX_EPISODE_SECONDS:
        raise ValueError(
            f"argument 'seconds': expected at most {MAX_EPISODE_SECONDS:g} s, got {seconds!r}"
        )
    return int(round(v / params.dt))


@dataclass(frozen=True)
class DisturbanceScenario:
    """External push of spec section 7(c), applied once per episode.

    The trigger is the first step at which ``||(s_x, s_y)|| <= trigger_fraction *
    ||(s_x, s_y)_0||`` on the undisturbed run; if that never happens within the episode, the
    step at ``fallback_time``. Because the rule looks at the whole undisturbed run,
    :func:`rollout` first runs the episodes undisturbed to find the trigger steps (the policy must
    be deterministic), then reruns them with the disturbance.

    Attributes:
        q_dist: ``(dx [m], dy [m], dtheta [rad])`` added in the world frame (or the absolute pose).
        trigger_fraction: distance fraction that triggers it.
        fallback_time: trigger time [s] for episodes that never reach the fraction.
        absolute: move the block to the pose ``q_dist`` instead of adding it.
    """

    q_dist: tuple[float, float, float] = (0.1, 0.03, math.pi / 2)
    trigger_fraction: float = 0.5
    fallback_time: float = 2.0
    absolute: bool = False


PAPER_DISTURBANCE = DisturbanceScenario()


class Simulator(Protocol):
    """What :func:`rollout` needs from a simulator of ``N`` episodes (states ``(., 6)`` float
    ``[m, m, rad, m, m, face]``, actions ``(., 3)`` ``[m/s, m/s, face]``)."""

    def reset(self, states: torch.Tensor) -> torch.Tensor:
        """Start the episodes at ``states (N, 6)``; returns the states it actually holds."""
        ...

    def step(
        self, index: torch.Tensor, states: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Advance episodes ``index (M,)`` long (current ``states (M, 6)``) by one ``dt`` under
        ``actions (M, 3)``; returns ``(next_states (M, 6), mode (M,) long)``."""
        ...

    def disturb(
        self, states: torch.Tensor, mask: torch.Tensor, q_dist: tuple[float, float, float],
        absolute: bool = False,
    ) -> torch.Tensor:  # fmt: skip
        """Apply the spec 7(c) push to episodes ``mask (N,)`` bool; returns all ``(N, 6)``."""
        ...


class AnalyticSimulator:
    """The quasi-static model of :mod:`ttdp.systems.pusher_slider` as a :class:`Simulator`."""

    def __init__(self, params: PusherSliderParams) -> None:
        self.params = params

    def reset(self, states: torch.Tensor) -> torch.Tensor:
        return states.clone()

    def step(
        self, index: torch.Tensor, states: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        return step_with_mode(states, actions, self.params, validate=False)

    def disturb(
        self, states: torch.Tensor, mask: torch.Tensor, q_dist: tuple[float, float, float],
        absolute: bool = False,
    ) -> torch.Tensor:  # fmt: skip
        return disturb(states, self.params, q_dist, absolute=absolute, mask=mask)


@dataclass(frozen=True)
class RolloutResult:
    """Outcome of a batch of episodes.

    Attributes:
        initial_states: ``(N, 6)``.
        final_states: ``(N, 6)`` state at the end, or the first state outside the domain.
        n_steps: episode length in steps.
        dt: time step [s].
        left_domain: ``(N,)`` bool.
        exit_step: ``(N,)`` long step index of the first state outside the domain, ``-1`` if none.
        entry_step: ``(N,)`` long first step from which the state stays in the criterion set to
            the end, ``-1`` if the final state is outside it (or the episode left the domain).
        switches: ``(N,)`` long number of face switches.
        returns: ``(N,)`` float sum of stage rewards (undiscounted, not multiplied by ``dt``).
        disturbed_step: ``(N,)`` long step at which the disturbance hit, ``-1`` if none.
        states: ``(T+1, N, 6)`` trajectory if recorded, else ``None`` (frozen after an exit).
        actions: ``(T, N, 3)`` if recorded, else ``None`` (zeros after an exit).
        modes: ``(T, N)`` long :class:`~ttdp.systems.pusher_slider.Mode` if recorded, else
            ``None`` (``-1`` after an exit).
        metrics: summary per spec section 8.
        discounted_returns: ``(N,)`` float ``sum_t discount^t R(s_t, a_t)`` over the episode's
            ``n_steps`` (not multiplied by ``dt``); an episode frozen early (domain exit, or
            ``stop_on_success``) earns the idle reward of its frozen state for its remaining
            steps, as if the block stayed there. ``None`` without ``compute_reward``.
    """

    initial_states: torch.Tensor
    final_states: torch.Tensor
    n_steps: int
    dt: float
    left_domain: torch.Tensor
    exit_step: torch.Tensor
    entry_step: torch.Tensor
    switches: torch.Tensor
    returns: torch.Tensor
    disturbed_step: torch.Tensor
    states: torch.Tensor | None
    actions: torch.Tensor | None
    modes: torch.Tensor | None
    metrics: EpisodeMetrics
    discounted_returns: torch.Tensor | None = None


def _run(
    policy: Policy,
    x0: torch.Tensor,
    params: PusherSliderParams,
    n_steps: int,
    *,
    record: bool,
    criterion: SuccessCriterion,
    stop_on_success: bool,
    scenario: DisturbanceScenario | None,
    trigger_step: torch.Tensor | None,
    reward_fn: bool,
    sim: Simulator,
    discount: float = DISCOUNT,
) -> tuple[RolloutResult, torch.Tensor]:
    n = x0.shape[0]
    dev, dt_ = x0.device, x0.dtype
    x = sim.reset(x0)
    minus1 = torch.full((n,), -1, dtype=torch.long, device=dev)
    alive = in_domain(x, params)
    exit_step = torch.where(alive, minus1, torch.zeros_like(minus1))
    inside = in_tolerance(x, criterion)
    last_out = torch.where(inside, minus1, torch.zeros_like(minus1))
    done_success = inside & alive & stop_on_success
    switches = torch.zeros(n, dtype=torch.long, device=dev)
    returns = torch.zeros(n, dtype=dt_, device=dev)
    disc_returns = torch.zeros(n, dtype=dt_, device=dev)
    # step from which an episode no longer acts (n_steps if it runs to the end)
    frozen_at = torch.where(alive & ~done_success, torch.full_like(minus1, n_steps),
                            torch.zeros_like(minus1))
    disturbed = minus1.clone()
    # last_out as it was before the current state counted: a disturbance that replaces the
    # state s_t must also replace s_t's contribution to it.
    prev_last_out = minus1.clone()
    r0 = torch.linalg.vector_norm(x[:, :2], dim=1)
    half_step = minus1.clone()  # first step with ||s_xy|| <= fraction * ||s_xy_0|| (undisturbed)
    frac = scenario.trigger_fraction if scenario is not None else 0.5
    traj = [x.clone()] if record else None
    acts, modes = ([], []) if record else (None, None)

    for t in range(n_steps + 1):
        hit = (half_step < 0) & (torch.linalg.vector_norm(x[:, :2], dim=1) <= frac * r0)
        half_step = torch.where(hit & alive, torch.full_like(half_step, t), half_step)
        # A disturbance hits s_t before the action of step t, so only while steps remain.
        if trigger_step is not None and t < n_steps:
            fire = (trigger_step == t) & alive & ~done_success
            if bool(fire.any()):
                x = sim.disturb(x, fire, scenario.q_dist, absolute=scenario.absolute)
                disturbed = torch.where(fire, torch.full_like(disturbed, t), disturbed)
                if record:
                    traj[-1] = x.clone()
                inside = in_tolerance(x, criterion)
                stamp = torch.full_like(last_out, t)
                last_out = torch.where(fire, torch.where(inside, prev_last_out, stamp), last_out)
                # Thrown out of the domain: the episode ends at this very state.
                out = fire & ~in_domain(x, params)
                exit_step = torch.where(out, torch.full_like(exit_step, t), exit_step)
                alive = alive & ~out
        if t == n_steps:
            break
        act = alive & ~done_success
        u_full = torch.zeros(n, ACTION_DIM, dtype=dt_, device=dev)
        m_full = torch.full((n,), -1, dtype=torch.long, device=dev)
        if bool(act.any()):
            xa = x[act]
            ua = check_actions(policy(xa), xa).to(dt_)
            nxt, m = sim.step(act.nonzero().squeeze(1), xa, ua)
            if reward_fn:
                ra = reward(xa, ua, params, validate=False)
                returns[act] += ra
                disc_returns[act] += discount**t * ra
            switches[act] += is_switch(xa, ua).long()
            x[act] = nxt
            u_full[act] = ua
            m_full[act] = m
        # exits and tolerance tracking on the new state s_{t+1}
        out = act & ~in_domain(x, params)
        exit_step = torch.where(out, torch.full_like(exit_step, t + 1), exit_step)
        alive = alive & ~out
        inside = in_tolerance(x, criterion)
        prev_last_out = torch.where(act, last_out, prev_last_out)
        last_out = torch.where(act & ~inside, torch.full_like(last_out, t + 1), last_out)
        if stop_on_success:
            done_success = done_success | (act & inside & alive)
        stopped = act & ~(alive & ~done_success)
        frozen_at = torch.where(stopped, torch.full_like(frozen_at, t + 1), frozen_at)
        if record:
            traj.append(x.clone())
            acts.append(u_full)
            modes.append(m_full)
        if not bool((alive & ~done_success).any()):
            # every episode has ended; pad the record and stop early
            if record:
                for _ in range(t + 1, n_steps):
                    traj.append(x.clone())
                    acts.append(torch.zeros_like(u_full))
                    modes.append(torch.full_like(m_full, -1))
            break

    left = exit_step >= 0
    final_in = in_tolerance(x, criterion) & ~left
    entry = torch.where(final_in, last_out + 1, minus1)
    if reward_fn:
        # frozen episodes idle at their last pose for the rest of the horizon:
        # sum_{t=t_f}^{T-1} g^t = (g^t_f - g^T) / (1 - g)  (T - t_f when g = 1)
        idle = torch.zeros(n, ACTION_DIM, dtype=dt_, device=dev)
        idle[:, 2] = x[:, 5]
        tf = frozen_at.to(dt_)
        if discount == 1.0:
            weight = n_steps - tf
        else:
            weight = (discount**tf - discount**n_steps) / (1.0 - discount)
        tail = frozen_at < n_steps
        if bool(tail.any()):
            r_idle = reward(x, idle, params, validate=False)
            disc_returns = disc_returns + torch.where(tail, weight * r_idle,
                                                      torch.zeros_like(r_idle))
    metrics = summarize(x, left, entry, params.dt, switches=switches,
                        discounted_returns=disc_returns if reward_fn else None)
    res = RolloutResult(
        initial_states=x0,
        final_states=x,
        n_steps=n_steps,
        dt=params.dt,
        left_domain=left,
        exit_step=exit_step,
        entry_step=entry,
        switches=switches,
        returns=returns,
        disturbed_step=disturbed,
        states=torch.stack(traj) if record else None,
        actions=torch.stack(acts)
        if record and acts
        else (torch.zeros(0, n, ACTION_DIM, dtype=dt_, device=dev) if record else None),
        modes=torch.stack(modes)
        if record and modes
        else (torch.zeros(0, n, dtype=torch.long, device=dev) if record else None),
        metrics=metrics,
        discounted_returns=disc_returns if reward_fn else None,
    )
    return res, half_step


def rollout(
    policy: Policy,
    init_states: torch.Tensor,
    params: PusherSliderParams,
    n_steps: int | None = None,
    *,
    record: bool = True,
    criterion: SuccessCriterion = PRIMARY,
    stop_on_success: bool = False,
    disturbance: DisturbanceScenario | None = None,
    compute_reward: bool = True,
    discount: float = DISCOUNT,
    simulator: Simulator | None = None,
) -> RolloutResult:
    """Run episodes of ``policy`` from ``init_states`` in parallel (spec section 8 protocol).

    Args:
        policy: ``policy(states (M, 6)) -> actions (M, 3)``; called each step on the episodes
            still running (``M <= N``), must be deterministic when ``disturbance`` is given.
        init_states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters (also the evaluation ``dt``).
        n_steps: steps per episode; ``None`` means 50 s (:func:`episode_steps`).
        record: keep the full trajectories (memory ``~ (T+1) N 6`` floats).
        criterion: tolerance set used for the first-entry time (success uses PRIMARY/STRICT).
        stop_on_success: freeze an episode once it enters the criterion set.
        disturbance: apply the scenario of spec 7(c) (two passes; see
            :class:`DisturbanceScenario`).
        compute_reward: accumulate the stage rewards into ``returns`` and
            ``discounted_returns``.
        discount: per-step discount of ``discounted_returns`` in ``(0, 1]`` (default: the
            pushing task's DP discount).
        simulator: what advances the episodes (default :class:`AnalyticSimulator` of
            ``params``); it is reset to ``init_states`` at the start of each pass.

    Returns:
        :class:`RolloutResult`.
    """
    x0 = check_states(init_states)
    n_steps = episode_steps(params) if n_steps is None else check_int("n_steps", n_steps, minimum=0)
    ok = isinstance(discount, (int, float)) and not isinstance(discount, bool)
    g = float(discount) if ok else math.nan
    if not (0.0 < g <= 1.0):
        raise ValueError(f"argument 'discount': expected a number in (0, 1], got {discount!r}")
    sim = AnalyticSimulator(params) if simulator is None else simulator
    trigger = None
    if disturbance is not None:
        if not isinstance(disturbance, DisturbanceScenario):
            raise TypeError(
                f"argument 'disturbance': expected a DisturbanceScenario, got {disturbance!r}"
            )
        _, half = _run(
            policy, x0, params, n_steps, record=False, criterion=criterion,
            stop_on_success=False, scenario=disturbance, trigger_step=None, reward_fn=False,
            sim=sim,
        )  # fmt: skip
        fallback = int(round(disturbance.fallback_time / params.dt))
        # Reached only at the last step (or never): fall back; a trigger at or past the end
        # never fires (a disturbance of the final state would not be mid-run).
        reached = (half >= 0) & (half < n_steps)
        trigger = torch.where(reached, half, torch.full_like(half, fallback))
    res, _ = _run(
        policy, x0, params, n_steps, record=record, criterion=criterion,
        stop_on_success=stop_on_success, scenario=disturbance, trigger_step=trigger,
        reward_fn=compute_reward, discount=g, sim=sim,
    )  # fmt: skip
    return res
