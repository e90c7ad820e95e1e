"""Cart-pole swing-up: 4-D state, 1 continuous horizontal force on the cart.

State ``(x, x_dot, theta, theta_dot)``: cart position [m], cart velocity [m/s], pole angle
from upright [rad] wrapped to ``[-pi, pi)`` (``+-pi`` hangs down), pole angular velocity
[rad/s]. Action ``(f,)``: force on the cart [N], ``|f| <= max_force``.

Dynamics: the frictionless cart-pole of Barto, Sutton & Anderson (1983) with the pole as a
uniform rod of half length ``l`` (Florian, "Correct equations for the dynamics of the
cart-pole system", 2007, eqs. 23-24 without friction)::

    tmp      = (f + m_p l theta_dot^2 sin(theta)) / (m_c + m_p)
    theta_dd = (g sin(theta) - cos(theta) tmp) / (l (4/3 - m_p cos^2(theta) / (m_c + m_p)))
    x_dd     = tmp - m_p l theta_dd cos(theta) / (m_c + m_p)

integrated by semi-implicit Euler (velocities first). The cart is confined to
``[-max_x, max_x]``; at a wall it stops (position clamped, velocity zeroed if pushing out).

Reward (maximised): ``-(w_x x^2 + w_v x_dot^2 + w_theta theta^2 + w_omega theta_dot^2 +
w_force (f / max_force)^2)``.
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
    "CartPoleParams",
    "CartPolePreset",
    "PRESETS",
    "step",
    "reward",
    "project",
    "success",
    "make_problem",
    "wrap_angle",
]


@dataclass(frozen=True)
class CartPoleParams:
    """Physical, grid-bound and reward parameters (SI units).

    Attributes:
        cart_mass, pole_mass: [kg]. half_length: half pole length [m]. gravity: [m/s^2].
        max_force: force limit [N]. max_x: track half length [m]. max_v: cart velocity grid
        bound [m/s]. max_omega: pole velocity grid bound [rad/s]. dt: [s].
        w_x, w_v, w_theta, w_omega, w_force: reward weights.
    """

    cart_mass: float = 1.0
    pole_mass: float = 0.1
    half_length: float = 0.5
    gravity: float = 9.81
    max_force: float = 10.0
    max_x: float = 2.0
    max_v: float = 4.0
    max_omega: float = 8.0
    dt: float = 0.05
    w_x: float = 0.1
    w_v: float = 0.01
    w_theta: float = 1.0
    w_omega: float = 0.01
    w_force: float = 0.001


def step(states: torch.Tensor, actions: torch.Tensor, params: CartPoleParams) -> torch.Tensor:
    """One semi-implicit Euler step.

    Args:
        states: ``(N, 4)`` float ``[m, m/s, rad, rad/s]``.
        actions: ``(N, 1)`` float ``[N]`` (clipped to the force limit).
        params: :class:`CartPoleParams`.

    Returns:
        ``(N, 4)`` next states (angle wrapped, cart on the track).
    """
    p = params
    x, v, th, om = states.unbind(1)
    f = actions[:, 0].clamp(-p.max_force, p.max_force)
    m_tot = p.cart_mass + p.pole_mass
    s, c = torch.sin(th), torch.cos(th)
    tmp = (f + p.pole_mass * p.half_length * om**2 * s) / m_tot
    th_dd = (p.gravity * s - c * tmp) / (p.half_length * (4.0 / 3.0 - p.pole_mass * c**2 / m_tot))
    x_dd = tmp - p.pole_mass * p.half_length * th_dd * c / m_tot
    v1 = v + p.dt * x_dd
    om1 = om + p.dt * th_dd
    x1 = x + p.dt * v1
    # A wall stops the cart: clamp the position and drop the outward velocity.
    at_hi, at_lo = x1 >= p.max_x, x1 <= -p.max_x
    v1 = torch.where((at_hi & (v1 > 0)) | (at_lo & (v1 < 0)), torch.zeros_like(v1), v1)
    x1 = x1.clamp(-p.max_x, p.max_x)
    return torch.stack([x1, v1, wrap_angle(th + p.dt * om1), om1], dim=1)


def reward(states: torch.Tensor, actions: torch.Tensor, params: CartPoleParams) -> torch.Tensor:
    """Quadratic reward (<= 0), ``(N,)``."""
    p = params
    x, v, th, om = states.unbind(1)
    th = wrap_angle(th)
    u = actions[:, 0] / p.max_force
    return -(p.w_x * x**2 + p.w_v * v**2 + p.w_theta * th**2 + p.w_omega * om**2
             + p.w_force * u**2)


def project(states: torch.Tensor, params: CartPoleParams) -> torch.Tensor:
    """Clamp position and velocities into the grid, wrap the angle."""
    p = params
    x, v, th, om = states.unbind(1)
    return torch.stack(
        [x.clamp(-p.max_x, p.max_x), v.clamp(-p.max_v, p.max_v), wrap_angle(th),
         om.clamp(-p.max_omega, p.max_omega)],
        dim=1,
    )


def success(
    trajectory: torch.Tensor,
    params: CartPoleParams,
    *,
    angle_tol: float = 0.3,
    hold: float = 1.0,
) -> torch.Tensor:
    """Swung up and held: ``|theta| <= angle_tol`` over the last ``hold`` seconds.

    Args:
        trajectory: ``(T + 1, N, 4)`` states.
        params: :class:`CartPoleParams` (for ``dt``).
        angle_tol: [rad]. hold: [s].

    Returns:
        ``(N,)`` bool.
    """
    k = max(1, min(trajectory.shape[0], int(round(hold / params.dt)) + 1))
    tail = trajectory[-k:, :, 2]
    return (wrap_angle(tail).abs() <= angle_tol).all(0)


@dataclass(frozen=True)
class CartPolePreset:
    """A named problem size with a matching solver configuration.

    Attributes:
        params: physics and reward. n_x, n_v, n_theta, n_omega: grid points per state axis.
        n_force: force nodes. gamma: discount. horizon: rollout length [s].
        state_order: TT order of ``(x, x_dot, theta, theta_dot)``.
        solver: :class:`ttdp.dp.SolverConfig`.
    """

    params: CartPoleParams = CartPoleParams()
    n_x: int = 31
    n_v: int = 31
    n_theta: int = 61
    n_omega: int = 41
    n_force: int = 21
    gamma: float = 0.98
    horizon: float = 8.0
    state_order: tuple[int, ...] = (0, 1, 2, 3)
    solver: SolverConfig = field(default_factory=SolverConfig)


PRESETS: dict[str, CartPolePreset] = {
    # 7 x 7 x 21 x 15 states, 5 forces: swings up from the bottom after a few iterations.
    "tiny": CartPolePreset(
        n_x=7, n_v=7, n_theta=21, n_omega=15, n_force=5, gamma=0.96, horizon=8.0,
        params=CartPoleParams(dt=0.08),
        solver=SolverConfig(eps_v=2e-3, eps_a=5e-3, max_rank_v=24, max_rank_a=40, n_v=8,
                            max_sweeps_a=5, delta_max=5e-3, max_iterations=15),
    ),
    "small": CartPolePreset(
        n_x=13, n_v=13, n_theta=31, n_omega=21, n_force=9, gamma=0.96, horizon=8.0,
        params=CartPoleParams(dt=0.08),
        solver=SolverConfig(eps_v=1e-3, eps_a=1e-3, max_rank_v=60, max_rank_a=100, n_v=4,
                            delta_max=1e-3, max_iterations=40),
    ),
    "default": CartPolePreset(
        solver=SolverConfig(eps_v=1e-4, eps_a=1e-4, max_rank_v=80, max_rank_a=80, n_v=5,
                            delta_max=1e-4, max_iterations=200),
    ),
}


def make_problem(preset: str | CartPolePreset = "default", **overrides: object) -> Problem:
    """Build the cart-pole :class:`~ttdp.dp.Problem` for a preset.

    Returns:
        Problem with states ``(x, x_dot, theta, theta_dot)`` (``theta`` periodic) and action
        ``force``; TT variable order from the preset's ``state_order``.
    """
    pr = resolve_preset(preset, PRESETS, CartPolePreset, overrides)
    p = pr.params
    sg = Grid.of(
        Axis.uniform(-p.max_x, p.max_x, pr.n_x, name="x"),
        Axis.uniform(-p.max_v, p.max_v, pr.n_v, name="x_dot"),
        Axis.uniform(-math.pi, math.pi, pr.n_theta, name="theta", periodic=True),
        Axis.uniform(-p.max_omega, p.max_omega, pr.n_omega, name="theta_dot"),
    )
    ag = Grid.of(Axis.uniform(-p.max_force, p.max_force, pr.n_force, name="force"))
    return Problem(
        name="cartpole",
        state_grid=sg,
        action_grid=ag,
        step=lambda s, a: step(s, a, p),
        reward=lambda s, a: reward(s, a, p),
        gamma=pr.gamma,
        dt=p.dt,
        project=lambda s: project(s, p),
        params=p,
        state_order=pr.state_order,
    )
