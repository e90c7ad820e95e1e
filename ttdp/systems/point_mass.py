"""Point mass with an obstacle: 2-D position state, 2-D velocity action.

State ``(x, y)`` [m] in the box ``[-size, size]^2``; action ``(v_x, v_y)`` [m/s] in
``[-max_speed, max_speed]^2``. Dynamics (velocity control, walls clamp)::

    p' = clip(p + dt v, -size, size)

Reward (maximised)::

    -w_goal |p - goal| / size - w_obstacle * depth(p) - w_action |v|^2 / max_speed^2

where ``depth(p) = max(0, 1 - |p - c| / r)`` is 0 outside the disk obstacle (centre ``c``,
radius ``r``) and grows to 1 at its centre. Success: the goal disk is reached within the
horizon and the obstacle is never entered.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from ..dp.config import SolverConfig
from ..dp.problem import Problem
from ..tt.cross import CrossConfig
from ..tt.grid import Axis, Grid
from ._common import resolve_preset
from .registry import register
from .rollout import grid_task

__all__ = [
    "TASK",
    "PointMassParams",
    "PointMassPreset",
    "PRESETS",
    "step",
    "reward",
    "project",
    "success",
    "obstacle_depth",
    "make_problem",
]


@dataclass(frozen=True)
class PointMassParams:
    """Parameters (SI units).

    Attributes:
        size: half side of the square workspace [m]. max_speed: velocity limit per axis [m/s].
        dt: time step [s]. goal: goal position [m]. goal_tol: radius of the goal disk [m].
        obstacle: obstacle centre [m]. obstacle_radius: [m].
        w_goal, w_obstacle, w_action: reward weights.
    """

    size: float = 1.0
    max_speed: float = 1.0
    dt: float = 0.1
    goal: tuple[float, float] = (0.6, 0.0)
    goal_tol: float = 0.1
    obstacle: tuple[float, float] = (0.0, 0.0)
    obstacle_radius: float = 0.3
    w_goal: float = 1.0
    w_obstacle: float = 5.0
    w_action: float = 0.05


def step(states: torch.Tensor, actions: torch.Tensor, params: PointMassParams) -> torch.Tensor:
    """``(N, 2) [m], (N, 2) [m/s] -> (N, 2) [m]``: Euler step, clamped to the workspace."""
    v = actions.clamp(-params.max_speed, params.max_speed)
    return (states + params.dt * v).clamp(-params.size, params.size)


def obstacle_depth(positions: torch.Tensor, params: PointMassParams) -> torch.Tensor:
    """``(N, 2) -> (N,)``: 0 outside the obstacle, ``1 - dist / radius`` inside."""
    c = torch.tensor(params.obstacle, dtype=positions.dtype, device=positions.device)
    dist = torch.linalg.vector_norm(positions - c, dim=1)
    return (1 - dist / params.obstacle_radius).clamp(min=0)


def reward(states: torch.Tensor, actions: torch.Tensor, params: PointMassParams) -> torch.Tensor:
    """``(N,)`` reward <= 0 (distance to goal, obstacle depth, action effort)."""
    p = params
    g = torch.tensor(p.goal, dtype=states.dtype, device=states.device)
    d_goal = torch.linalg.vector_norm(states - g, dim=1) / p.size
    effort = (actions**2).sum(1) / p.max_speed**2
    return -(p.w_goal * d_goal + p.w_obstacle * obstacle_depth(states, p) + p.w_action * effort)


def project(states: torch.Tensor, params: PointMassParams) -> torch.Tensor:
    """Clamp positions into the workspace."""
    return states.clamp(-params.size, params.size)


def success(trajectory: torch.Tensor, params: PointMassParams) -> torch.Tensor:
    """Goal disk reached at some step and the obstacle never entered.

    Args:
        trajectory: ``(T + 1, N, 2)`` positions.
        params: :class:`PointMassParams`.

    Returns:
        ``(N,)`` bool.
    """
    t1, n, _ = trajectory.shape
    flat = trajectory.reshape(-1, 2)
    g = torch.tensor(params.goal, dtype=flat.dtype, device=flat.device)
    reached = (torch.linalg.vector_norm(flat - g, dim=1) <= params.goal_tol).view(t1, n).any(0)
    hit = (obstacle_depth(flat, params) > 0).view(t1, n).any(0)
    return reached & ~hit


@dataclass(frozen=True)
class PointMassPreset:
    """A named problem size with a matching solver configuration.

    Attributes:
        params: physics and reward. n_pos: grid points per position axis. n_vel: points per
        velocity axis. gamma: discount. horizon: rollout length for success [s].
        solver: :class:`ttdp.dp.SolverConfig`.
        eval_every: periodic closed-loop evaluation every this many iterations (0: never).
        eval_episodes: episodes of that evaluation.
    """

    params: PointMassParams = PointMassParams()
    n_pos: int = 81
    n_vel: int = 11
    gamma: float = 0.95
    horizon: float = 8.0
    solver: SolverConfig = field(default_factory=SolverConfig)
    eval_every: int = 0
    eval_episodes: int = 100


PRESETS: dict[str, PointMassPreset] = {
    "tiny": PointMassPreset(
        n_pos=31, n_vel=9, gamma=0.95, horizon=8.0,
        solver=SolverConfig(
            value=CrossConfig(eps=1e-4, max_rank=31, max_sweeps=10),
            advantage=CrossConfig(eps=1e-4, max_rank=60, max_sweeps=10), n_v=4, delta_max=1e-3,
            max_iterations=30,
        ),
    ),
    "default": PointMassPreset(
        n_pos=101, n_vel=21, gamma=0.97, horizon=10.0,
        params=PointMassParams(dt=0.05),
        solver=SolverConfig(
            value=CrossConfig(eps=1e-4, max_rank=80, max_sweeps=10),
            advantage=CrossConfig(eps=1e-4, max_rank=100, max_sweeps=10), n_v=5, delta_max=1e-4,
            max_iterations=150,
        ),
    ),
}


def make_problem(preset: str | PointMassPreset = "default", **overrides: object) -> Problem:
    """Build the point-mass :class:`~ttdp.dp.Problem` for a preset.

    Args:
        preset: a name in :data:`PRESETS` or a :class:`PointMassPreset`.
        **overrides: fields of :class:`PointMassPreset` to replace.

    Returns:
        Problem with states ``(x, y)`` and actions ``(v_x, v_y)``.
    """
    pr = resolve_preset(preset, PRESETS, PointMassPreset, overrides)
    p = pr.params
    sg = Grid.of(
        Axis.uniform(-p.size, p.size, pr.n_pos, name="x"),
        Axis.uniform(-p.size, p.size, pr.n_pos, name="y"),
    )
    ag = Grid.of(
        Axis.uniform(-p.max_speed, p.max_speed, pr.n_vel, name="vx"),
        Axis.uniform(-p.max_speed, p.max_speed, pr.n_vel, name="vy"),
    )
    return Problem(
        name="point_mass",
        state_grid=sg,
        action_grid=ag,
        step=lambda s, a: step(s, a, p),
        reward=lambda s, a: reward(s, a, p),
        gamma=pr.gamma,
        dt=p.dt,
        project=lambda s: project(s, p),
        params=p,
    )


TASK = register(grid_task(
    "point_mass", PRESETS, make_problem, success, seed=20252,
    description="point mass reaching a target around an obstacle (2-D state, 2-D velocity)",
    keep=lambda x, pr: obstacle_depth(x, pr.params) == 0,
))
