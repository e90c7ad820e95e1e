"""Pusher-slider stage reward (spec section 6): the paper's eq. (2) or the authors' cost.

The DP maximizes the reward; both modes are non-positive and 0 only at the goal. The
``paper`` reward mixes metres and radians as in the paper (optionally rebalanced by
``weights``); the ``authors`` reward is dimensionless. Neither multiplies by ``dt``: the
Bellman backup does that where the problem asks for it.
"""

from __future__ import annotations

import torch

from .dynamics import check_actions, check_states, step, wrap_angle
from .params import PusherSliderParams, RewardConfig

__all__ = ["RewardConfig", "reward", "is_switch", "boundary_penalty"]


def is_switch(states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """``(N,)`` bool: the action's face ``c_n`` differs from the current face ``c_c``."""
    return states[:, 5].round() != actions[:, 2].round()


def reward(
    states: torch.Tensor,
    actions: torch.Tensor,
    params: PusherSliderParams,
    config: RewardConfig | None = None,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Stage reward ``R(s, a)`` (higher is better).

    ``paper``: ``R = -||diag(w) q_s|| (1 + gamma1 [c_n != c_c] + gamma2 ||(v_n, v_t)||)`` with
    ``q_s = (s_x, s_y, wrap(s_theta))`` [m, m, rad] (eq. (2) of the paper).

    ``authors``: ``R = -(0.5 e_p / sigma_p + 0.5 e_theta / sigma_theta + switch_cost [switch])``
    with ``e_p`` the mean of ``||(s_x, s_y)||`` and ``e_theta`` the mean of ``|s_theta|`` over
    the current and the next state (the next state from :func:`step` with ``params``; the
    angles are used as stored, i.e. unwrapped under the ``authors_code`` preset, as in [A]).

    Both modes subtract the optional boundary penalty
    ``w_b sum_{x,y} (relu(d) / m)^2`` (see :class:`RewardConfig`; off by default).

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        actions: ``(N, 3)`` float ``[m/s, m/s, face]``.
        params: model parameters (``params.reward`` is used when ``config`` is None).
        config: reward configuration overriding ``params.reward``.
        validate: check the inputs.

    Returns:
        ``(N,)`` float rewards, dtype/device of ``states``.
    """
    if validate:
        states = check_states(states)
        actions = check_actions(actions, states)
    cfg = params.reward if config is None else config
    if not isinstance(cfg, RewardConfig):
        raise TypeError(f"argument 'config': expected a RewardConfig, got {cfg!r}")
    actions = actions.to(states.dtype)
    switch = is_switch(states, actions).to(states.dtype)
    if cfg.mode == "paper":
        wx, wy, wt = cfg.weights
        q = torch.stack(
            [wx * states[:, 0], wy * states[:, 1], wt * wrap_angle(states[:, 2])], dim=1
        )
        speed = torch.linalg.vector_norm(actions[:, :2], dim=1)
        r = -torch.linalg.vector_norm(q, dim=1) * (
            1.0 + cfg.gamma1_switch * switch + cfg.gamma2_velocity * speed
        )
    else:
        nxt = step(states, actions, params, validate=False)
        e_p = 0.5 * (
            torch.linalg.vector_norm(states[:, :2], dim=1)
            + torch.linalg.vector_norm(nxt[:, :2], dim=1)
        )
        e_t = 0.5 * (states[:, 2].abs() + nxt[:, 2].abs())
        r = -(0.5 * e_p / cfg.sigma_p + 0.5 * e_t / cfg.sigma_theta + cfg.switch_cost * switch)
    if cfg.boundary_weight > 0:
        r = r - cfg.boundary_weight * boundary_penalty(states, params, cfg.boundary_margin)
    return r


def boundary_penalty(
    states: torch.Tensor, params: PusherSliderParams, margin: float
) -> torch.Tensor:
    """``(N,)`` sum over x and y of ``(relu(d) / margin)^2``, with ``d`` the depth of the block
    centre inside the outer band of width ``margin`` [m] of the block domain (0 inside)."""
    out = torch.zeros_like(states[:, 0])
    for col, (lo, hi) in ((0, params.s_x_bounds), (1, params.s_y_bounds)):
        x = states[:, col]
        d = torch.relu(torch.maximum(lo + margin - x, x - (hi - margin)))
        out = out + (d / margin) ** 2
    return out
