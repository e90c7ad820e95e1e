"""Pendulum swing-up: a torque-limited point-mass pendulum, 2-D state, 1 continuous torque.

State ``(theta, omega)``: angle from the upright position [rad], wrapped to ``[-pi, pi)``
(``theta = 0`` is upright, ``+-pi`` hangs down), and angular velocity [rad/s]. Action
``(u,)``: joint torque [N m], ``|u| <= max_torque``.

Dynamics (point mass ``m`` at distance ``l``, viscous damping ``b``, gravity ``g``)::

    theta'' = (g / l) sin(theta) + (u - b theta') / (m l^2)

integrated by semi-implicit Euler with step ``dt`` (velocity first, then angle with the new
velocity), which keeps the energy of the undamped pendulum bounded. With ``max_torque`` below
``m g l`` the pendulum cannot be lifted directly and must pump energy.

Reward (maximised): ``-(w_angle theta^2 + w_speed omega^2 + w_torque (u / max_torque)^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from ..dp.config import SolverConfig
from ..dp.problem import Problem
from ..tt.grid import Axis, Grid
from ._common import resolve_preset
from .angles import wrap_angle

__all__ = [
    "PendulumParams",
    "PendulumPreset",
    "PRESETS",
    "step",
    "reward",
    "project",
    "success",
    "make_problem",
    "wrap_angle",
]


@dataclass(frozen=True)
class PendulumParams:
    """Physical and reward parameters (SI units).

    Attributes:
        mass: bob mass [kg]. length: rod length [m]. gravity: [m/s^2].
        damping: viscous joint damping [N m s/rad].
        max_torque: torque limit [N m] (the action grid spans ``[-max_torque, max_torque]``).
        max_speed: velocity bound of the state grid [rad/s] (next states are clamped to it).
        dt: integration step [s].
        w_angle, w_speed, w_torque: reward weights.
    """

    mass: float = 1.0
    length: float = 1.0
    gravity: float = 9.81
    damping: float = 0.01
    max_torque: float = 5.0
    max_speed: float = 8.0
    dt: float = 0.05
    w_angle: float = 1.0
    w_speed: float = 0.1
    w_torque: float = 0.01


def step(states: torch.Tensor, actions: torch.Tensor, params: PendulumParams) -> torch.Tensor:
    """One semi-implicit Euler step.

    Args:
        states: ``(N, 2)`` float ``[rad, rad/s]``.
        actions: ``(N, 1)`` float ``[N m]`` (clipped to the torque limit).
        params: :class:`PendulumParams`.

    Returns:
        ``(N, 2)`` next states, angle wrapped to ``[-pi, pi)``, dtype/device of ``states``.
    """
    p = params
    theta, omega = states[:, 0], states[:, 1]
    u = actions[:, 0].clamp(-p.max_torque, p.max_torque)
    inertia = p.mass * p.length**2
    acc = (p.gravity / p.length) * torch.sin(theta) + (u - p.damping * omega) / inertia
    omega1 = omega + p.dt * acc
    theta1 = wrap_angle(theta + p.dt * omega1)
    return torch.stack([theta1, omega1], dim=1)


def reward(states: torch.Tensor, actions: torch.Tensor, params: PendulumParams) -> torch.Tensor:
    """Quadratic reward (<= 0), ``(N,)``; 0 only upright at rest with zero torque."""
    p = params
    theta = wrap_angle(states[:, 0])
    u = actions[:, 0] / p.max_torque
    return -(p.w_angle * theta**2 + p.w_speed * states[:, 1] ** 2 + p.w_torque * u**2)


def project(states: torch.Tensor, params: PendulumParams) -> torch.Tensor:
    """Wrap the angle and clamp the velocity into the grid, ``(N, 2) -> (N, 2)``."""
    theta = wrap_angle(states[:, 0])
    omega = states[:, 1].clamp(-params.max_speed, params.max_speed)
    return torch.stack([theta, omega], dim=1)


def success(
    trajectory: torch.Tensor,
    params: PendulumParams,
    *,
    angle_tol: float = 0.3,
    speed_tol: float = 1.0,
) -> torch.Tensor:
    """Swing-up achieved: the final state is upright and slow.

    Args:
        trajectory: ``(T + 1, N, 2)`` states of a rollout.
        params: unused (kept for a uniform signature across systems).
        angle_tol: ``|theta_T| <= angle_tol`` [rad]. speed_tol: ``|omega_T| <= speed_tol`` [rad/s].

    Returns:
        ``(N,)`` bool.
    """
    last = trajectory[-1]
    return (wrap_angle(last[:, 0]).abs() <= angle_tol) & (last[:, 1].abs() <= speed_tol)


@dataclass(frozen=True)
class PendulumPreset:
    """A named problem size with a matching solver configuration.

    Attributes:
        params: physics and reward. n_theta, n_omega, n_torque: grid points per axis.
        gamma: discount. horizon: rollout length for the success test [s].
        solver: :class:`ttdp.dp.SolverConfig` tuned for this size.
    """

    params: PendulumParams = PendulumParams()
    n_theta: int = 101
    n_omega: int = 101
    n_torque: int = 41
    gamma: float = 0.98
    horizon: float = 10.0
    solver: SolverConfig = field(default_factory=SolverConfig)


PRESETS: dict[str, PendulumPreset] = {
    # 31 x 31 states, 11 torques: dense VI in well under a second (tests).
    "tiny": PendulumPreset(
        params=PendulumParams(max_torque=5.0, max_speed=8.0, dt=0.1),
        n_theta=31,
        n_omega=31,
        n_torque=11,
        gamma=0.95,
        horizon=8.0,
        solver=SolverConfig(
            eps_v=1e-4, eps_a=1e-4, max_rank_v=31, max_rank_a=40, n_v=4, alpha=1.0,
            delta_max=1e-3, max_iterations=30,
        ),
    ),
    "default": PendulumPreset(
        params=PendulumParams(max_torque=5.0, max_speed=8.0, dt=0.05),
        n_theta=101,
        n_omega=101,
        n_torque=41,
        gamma=0.98,
        horizon=10.0,
        solver=SolverConfig(
            eps_v=1e-4, eps_a=1e-4, max_rank_v=60, max_rank_a=80, n_v=5, alpha=1.0,
            delta_max=1e-4, max_iterations=200,
        ),
    ),
    # The authors' notebook: 100 x 100 states on [-pi, pi] x [-4 pi, 4 pi], 200 torques with
    # |u| <= 0.25 m g l, dt = 0.01 s, gamma = 0.999, reward times dt.
    "paper": PendulumPreset(
        params=PendulumParams(
            max_torque=0.25 * 9.81, max_speed=4 * math.pi, dt=0.01, damping=0.01,
            w_angle=1.0, w_speed=0.0, w_torque=0.1,
        ),
        n_theta=100,
        n_omega=99,
        n_torque=199,
        gamma=0.999,
        horizon=20.0,
        solver=SolverConfig(
            eps_v=1e-3, eps_a=1e-3, max_rank_v=100, max_rank_a=100, n_v=1, alpha=1.0,
            delta_max=1e-5, max_iterations=1000, reward_scaling="dt",
        ),
    ),
}


def make_problem(preset: str | PendulumPreset = "default", **overrides: object) -> Problem:
    """Build the pendulum :class:`~ttdp.dp.Problem` for a preset.

    Args:
        preset: a name in :data:`PRESETS` or a :class:`PendulumPreset`.
        **overrides: fields of :class:`PendulumPreset` to replace (e.g. ``n_theta=41``).

    Returns:
        Problem with state grid ``theta`` (periodic, ``[-pi, pi)``) x ``omega``
        (``[-max_speed, max_speed]``) and action grid ``torque``.
    """
    pr = resolve_preset(preset, PRESETS, PendulumPreset, overrides)
    p = pr.params
    sg = Grid.of(
        Axis.uniform(-math.pi, math.pi, pr.n_theta, name="theta", periodic=True),
        Axis.uniform(-p.max_speed, p.max_speed, pr.n_omega, name="omega"),
    )
    ag = Grid.of(Axis.uniform(-p.max_torque, p.max_torque, pr.n_torque, name="torque"))
    return Problem(
        name="pendulum",
        state_grid=sg,
        action_grid=ag,
        step=lambda s, a: step(s, a, p),
        reward=lambda s, a: reward(s, a, p),
        gamma=pr.gamma,
        dt=p.dt,
        project=lambda s: project(s, p),
        params=p,
    )
