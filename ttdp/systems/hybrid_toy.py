"""Hybrid toy: a 2-D point mass that picks one of four thrust directions (discrete) and a
continuous speed along it. Small enough for dense dynamic programming.

State ``(x, y)`` [m] in ``[-size, size]^2``. Action ``(k, s)``: direction ``k`` in
``{0, 1, 2, 3}`` (``+x, +y, -x, -y``, i.e. angle ``k pi / 2``) and speed ``s`` in
``[0, max_speed]`` [m/s]. Dynamics::

    p' = clip(p + dt s (cos(k pi/2), sin(k pi/2)), -size, size)

Reward (maximised): ``-w_goal |p - goal|^2 / size^2 - w_action s / max_speed -
w_switch [k odd]``; the last term makes the two pairs of directions cost differently, so the
discrete choice matters beyond geometry. Success: the final position lies in the goal disk.
"""

from __future__ import annotations

import math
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
    "HybridToyParams",
    "HybridToyPreset",
    "PRESETS",
    "step",
    "reward",
    "project",
    "success",
    "make_problem",
]


@dataclass(frozen=True)
class HybridToyParams:
    """Parameters (SI units).

    Attributes:
        size: half side of the workspace [m]. max_speed: speed limit [m/s]. dt: [s].
        goal: goal position [m]. goal_tol: goal disk radius [m].
        w_goal, w_action, w_switch: reward weights (``w_switch``: cost of the y thrusters).
    """

    size: float = 1.0
    max_speed: float = 1.0
    dt: float = 0.1
    goal: tuple[float, float] = (0.25, -0.25)
    goal_tol: float = 0.12
    w_goal: float = 1.0
    w_action: float = 0.05
    w_switch: float = 0.02


def _directions(k: torch.Tensor) -> torch.Tensor:
    ang = k.round() * (math.pi / 2)
    return torch.stack([torch.cos(ang), torch.sin(ang)], dim=1)


def step(states: torch.Tensor, actions: torch.Tensor, params: HybridToyParams) -> torch.Tensor:
    """``(N, 2) [m], (N, 2) [direction index, m/s] -> (N, 2) [m]``."""
    speed = actions[:, 1].clamp(0.0, params.max_speed)
    v = speed.unsqueeze(1) * _directions(actions[:, 0])
    return (states + params.dt * v).clamp(-params.size, params.size)


def reward(states: torch.Tensor, actions: torch.Tensor, params: HybridToyParams) -> torch.Tensor:
    """``(N,)`` reward <= 0."""
    p = params
    g = torch.tensor(p.goal, dtype=states.dtype, device=states.device)
    d2 = ((states - g) ** 2).sum(1) / p.size**2
    odd = torch.remainder(actions[:, 0].round(), 2)
    return -(p.w_goal * d2 + p.w_action * actions[:, 1] / p.max_speed + p.w_switch * odd)


def project(states: torch.Tensor, params: HybridToyParams) -> torch.Tensor:
    """Clamp positions into the workspace."""
    return states.clamp(-params.size, params.size)


def success(trajectory: torch.Tensor, params: HybridToyParams) -> torch.Tensor:
    """``(T + 1, N, 2)`` positions -> ``(N,)`` bool: final position within ``goal_tol``."""
    last = trajectory[-1]
    g = torch.tensor(params.goal, dtype=last.dtype, device=last.device)
    return torch.linalg.vector_norm(last - g, dim=1) <= params.goal_tol


@dataclass(frozen=True)
class HybridToyPreset:
    """A named problem size with a matching solver configuration.

    Attributes:
        params: physics and reward. n_pos: points per position axis. n_speed: speed nodes.
        gamma: discount. horizon: rollout length [s]. solver: :class:`ttdp.dp.SolverConfig`.
        eval_every: periodic closed-loop evaluation every this many iterations (0: never).
        eval_episodes: episodes of that evaluation.
    """

    params: HybridToyParams = HybridToyParams()
    n_pos: int = 81
    n_speed: int = 11
    gamma: float = 0.95
    horizon: float = 6.0
    solver: SolverConfig = field(default_factory=SolverConfig)
    eval_every: int = 0
    eval_episodes: int = 100


PRESETS: dict[str, HybridToyPreset] = {
    "tiny": HybridToyPreset(
        n_pos=31, n_speed=6, gamma=0.95, horizon=6.0,
        solver=SolverConfig(
            value=CrossConfig(eps=1e-4, max_rank=31, max_sweeps=10),
            advantage=CrossConfig(eps=1e-4, max_rank=60, max_sweeps=10), n_v=4, delta_max=1e-3,
            max_iterations=30,
        ),
    ),
    "default": HybridToyPreset(
        n_pos=101, n_speed=21, gamma=0.97, horizon=8.0, params=HybridToyParams(dt=0.05),
        solver=SolverConfig(
            value=CrossConfig(eps=1e-4, max_rank=80, max_sweeps=10),
            advantage=CrossConfig(eps=1e-4, max_rank=100, max_sweeps=10), n_v=5, delta_max=1e-4,
            max_iterations=150,
        ),
    ),
}


def make_problem(preset: str | HybridToyPreset = "default", **overrides: object) -> Problem:
    """Build the hybrid-toy :class:`~ttdp.dp.Problem` for a preset.

    Returns:
        Problem with states ``(x, y)`` and actions ``(direction, speed)``; ``direction`` is a
        discrete axis with values ``0, 1, 2, 3``.
    """
    pr = resolve_preset(preset, PRESETS, HybridToyPreset, overrides)
    p = pr.params
    sg = Grid.of(
        Axis.uniform(-p.size, p.size, pr.n_pos, name="x"),
        Axis.uniform(-p.size, p.size, pr.n_pos, name="y"),
    )
    ag = Grid.of(
        Axis.discrete((0.0, 1.0, 2.0, 3.0), name="direction"),
        Axis.uniform(0.0, p.max_speed, pr.n_speed, name="speed"),
    )
    return Problem(
        name="hybrid_toy",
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
    "hybrid_toy", PRESETS, make_problem, success, seed=20253,
    description="hybrid toy: a continuous move with a discrete mode (2-D state)",
))
