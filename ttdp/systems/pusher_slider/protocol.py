"""The pushing task's evaluation protocol (spec section 8) and its entry in the task registry.

:func:`evaluate_policy` runs a feedback law from a seeded initial-state set with the
tolerances, domain exits and optional disturbance of the protocol; :data:`TASK` is the
``"pusher"`` task that ``ttdp train pusher`` and everything above ``systems/`` use.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from ..registry import register
from ..task import Evaluation, Task
from .dynamics import projection_spec
from .episode import simulate_episode
from .initial_states import INITIAL_SET_SEEDS, initial_states
from .metrics import PRIMARY, in_domain, in_tolerance
from .params import PusherSliderParams
from .presets import TRAIN_PRESETS, PusherTrainPreset
from .rollout import DisturbanceScenario, RolloutResult, Simulator, rollout
from .task import grid_params

__all__ = ["evaluate_policy", "evaluate", "success", "summary_lines", "TASK"]

EPISODE_SECONDS = 50.0
"""Length of an evaluation episode [s] (spec section 8)."""


def evaluate_policy(
    policy: Callable[[torch.Tensor], torch.Tensor],
    preset: PusherTrainPreset,
    *,
    episodes: int,
    which: str = "full",
    seed: int | None = None,
    params: PusherSliderParams | None = None,
    disturbance: DisturbanceScenario | None = None,
    simulator: Simulator | None = None,
) -> RolloutResult:
    """Closed-loop rollouts from a seeded initial-state set (spec section 8).

    Args:
        policy: ``(N, 6) -> (N, 3)``.
        preset: the training preset (model parameters and discount).
        episodes: number of initial states (a prefix of the set of 1,000 when ``seed`` is None).
        which: ``"central"`` or ``"full"``.
        seed: generator seed; ``None`` uses the set's fixed seed.
        params: model to evaluate on (default: the training model).
        disturbance: optional disturbance scenario (spec 7c).
        simulator: what steps the episodes (default: the quasi-static model of ``params``),
            e.g. :class:`ttdp.sim.mujoco.MujocoSimulator`.

    Returns:
        :class:`~ttdp.systems.pusher_slider.rollout.RolloutResult` (trajectories not recorded).
    """
    params = preset.params if params is None else params
    x0 = initial_states(which, n=episodes, seed=seed, params=params)
    return rollout(policy, x0, params, record=False, disturbance=disturbance,
                   discount=preset.gamma, simulator=simulator)


def summary_lines(d: dict[str, float]) -> tuple[str, ...]:
    """The human-readable summary of :func:`evaluate`'s metrics (``ttdp evaluate``)."""
    return (
        f"  success (primary: |x|,|y| <= 3 cm, |theta| <= 15 deg): {100 * d['success_rate']:.1f}%",
        f"  success (strict: ||(x,y)|| <= 2 cm, |theta| <= 0.1 rad): "
        f"{100 * d['strict_success_rate']:.1f}%",
        f"  final position error: median {100 * d['position_error_median']:.2f} cm, "
        f"p95 {100 * d['position_error_p95']:.2f} cm",
        f"  final angle error: median {d['theta_error_median']:.3f} rad, "
        f"p95 {d['theta_error_p95']:.3f} rad",
        f"  time to reach: median {d['entry_time_median']:.1f} s, "
        f"p95 {d['entry_time_p95']:.1f} s",
        f"  left the domain: {d['episodes_left_domain']} episodes",
    )


def evaluate(policy: Callable[[torch.Tensor], torch.Tensor], preset: PusherTrainPreset, *,
             episodes: int, which: str, seed: int | None, **options: Any) -> Evaluation:
    """:func:`evaluate_policy` as the task's protocol; ``options``: ``params``,
    ``disturbance``, ``simulator`` (see there).

    Returns:
        :class:`~ttdp.systems.task.Evaluation` whose metrics are those of
        :meth:`~ttdp.systems.pusher_slider.metrics.EpisodeMetrics.as_dict` plus
        ``episodes_left_domain``.
    """
    bad = sorted(set(options) - {"params", "disturbance", "simulator"})
    if bad:
        raise ValueError(f"task 'pusher': unknown evaluation options {bad}")
    res = evaluate_policy(policy, preset, episodes=episodes, which=which, seed=seed, **options)
    m = res.metrics
    d = m.as_dict()
    d["episodes_left_domain"] = int(res.left_domain.sum())
    return Evaluation(m.n, m.success_rate, m.strict_success_rate, m.left_domain_rate, d,
                      summary_lines(d))


def success(trajectory: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    """``(T + 1, N, 6)`` trajectory -> ``(N,)`` bool: the final state is inside the primary
    tolerance and the block never left the domain (spec section 8)."""
    inside = in_domain(trajectory.reshape(-1, 6), params).reshape(trajectory.shape[:2]).all(0)
    return in_tolerance(trajectory[-1], PRIMARY) & inside


def _initial_states(preset: PusherTrainPreset, which: str, n: int,
                    seed: int | None) -> torch.Tensor:
    return initial_states(which, n=n, seed=seed, params=preset.params)


def _runtime_projection(preset: PusherTrainPreset) -> list[dict]:
    # onto the extent of the training grid (its margin), as the DP's own projection
    return projection_spec(grid_params(preset.grids, preset.params))


TASK = register(Task(
    name="pusher",
    presets=TRAIN_PRESETS,
    default_preset="quick",
    make_problem=PusherTrainPreset.problem,
    initial_states=_initial_states,
    success=success,
    horizon=lambda preset: EPISODE_SECONDS,
    initial_sets=("full", *sorted(set(INITIAL_SET_SEEDS) - {"full"})),
    evaluate=evaluate,
    simulate=simulate_episode,
    runtime_projection=_runtime_projection,
    description="planar pushing of a square block to a target pose (quasi-static, 4 faces)",
))
