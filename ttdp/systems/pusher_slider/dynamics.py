"""Pusher-slider dynamics: contact modes, face switching, explicit Euler (the state checks,
projection and disturbance are :mod:`ttdp.systems.pusher_slider.states`).

Implements the pusher-slider model: frames and faces, contact modes, face switching, wrapping
and clipping, the weighted block and the disturbance (quasi-static pushing with an ellipsoidal
limit surface after Hogan & Rodriguez, WAFR 2016), specified in ``docs/pusher_slider.md``;
"spec section N" in this package refers to its numbered sections. Everything is batched over
the first axis, pure torch, and follows the device and dtype of ``states``.

State ``(N, 6)``: ``[s_x, s_y, s_theta, p_x, p_y, c_c]`` in ``[m, m, rad, m, m, face]``, where
``(p_x, p_y)`` is the pusher centre in the frame of face ``c_c``. Action ``(N, 3)``:
``[v_n, v_t, c_n]`` in ``[m/s, m/s, face]``, the pusher velocity along the axes of face ``c_n``.
Faces are integer-valued floats in ``{0, 1, 2, 3}`` (0 left, 1 bottom, 2 right, 3 top in the
body frame; face frame ``F_k`` is the body frame rotated by ``beta_k = k pi / 2``).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import torch

from ..._validate import check_tensor
from ..angles import wrap_angle
from .params import PusherSliderParams

# The state checks, the projection and the disturbance live in .states; imported here for the
# mechanics below and re-exported for the importers that name this module.
from .states import (
    ACTION_DIM,
    STATE_DIM,
    check_actions,
    check_states,
    disturb,
    project,
    projection_spec,
)

__all__ = [
    "Mode",
    "Derivatives",
    "StepResult",
    "cone_slopes",
    "stick_threshold",
    "derivatives",
    "mode",
    "step",
    "step_with_mode",
    "project",
    "projection_spec",
    "wrap_angle",
    "pusher_world_position",
    "face_rotation",
    "disturb",
    "check_states",
    "check_actions",
    "STATE_DIM",
    "ACTION_DIM",
]



class Mode(IntEnum):
    """Contact mode of one step (spec section 3; ``RELOCATE`` only with ``switch_costs_step``)."""

    STICK = 0
    SLIDE_UP = 1
    SLIDE_DOWN = 2
    FREE = 3
    RELOCATE = 4


class Derivatives(NamedTuple):
    """Time derivatives of one step and the mode that produced them.

    Attributes:
        rates: ``(N, 5)`` float ``d/dt [s_x, s_y, s_theta, p_x, p_y]`` in
            ``[m/s, m/s, rad/s, m/s, m/s]``.
        mode: ``(N,)`` long, values of :class:`Mode`.
    """

    rates: torch.Tensor
    mode: torch.Tensor


class StepResult(NamedTuple):
    """Next states and the mode of the step. ``next_states (N, 6)``, ``mode (N,)`` long."""

    next_states: torch.Tensor
    mode: torch.Tensor


# ----- small geometry helpers -----------------------------------------------------------------
_COS_BETA = (1.0, 0.0, -1.0, 0.0)
_SIN_BETA = (0.0, 1.0, 0.0, -1.0)


def face_rotation(face: torch.Tensor, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact ``(cos beta_k, sin beta_k)`` for face indices ``face (N,)`` long."""
    c = torch.tensor(_COS_BETA, dtype=dtype, device=face.device)[face]
    s = torch.tensor(_SIN_BETA, dtype=dtype, device=face.device)[face]
    return c, s


def _rotate(c: torch.Tensor, s: torch.Tensor, x: torch.Tensor, y: torch.Tensor):
    return c * x - s * y, s * x + c * y


def pusher_world_position(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    """World position of the pusher centre, ``s_xy + R(s_theta + beta_cc) (p_x, p_y)``.

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters (unused beyond the signature; kept for symmetry).

    Returns:
        ``(N, 2)`` float [m].
    """
    x = check_states(states)
    k = x[:, 5].round().long()
    cb, sb = face_rotation(k, x.dtype)
    fx, fy = _rotate(cb, sb, x[:, 3], x[:, 4])
    ct, st = torch.cos(x[:, 2]), torch.sin(x[:, 2])
    wx, wy = _rotate(ct, st, fx, fy)
    return torch.stack([x[:, 0] + wx, x[:, 1] + wy], dim=1)


# ----- mechanics ------------------------------------------------------------------------------
def _local_geometry(p_y: torch.Tensor, face: torch.Tensor, params: PusherSliderParams):
    """Contact x, contact y and c^2 relative to the centre of pressure, in face frame ``face``."""
    xc = params.x_c
    c2 = params.c * params.c
    if not params.weighted:
        return torch.full_like(p_y, xc), p_y, c2, None, None
    cb, sb = face_rotation(face, p_y.dtype)
    rx, ry = params.rho
    big_x = cb * rx + sb * ry  # (X, Y) = R(-beta_k) rho
    big_y = -sb * rx + cb * ry
    return xc - big_x, p_y - big_y, c2, big_x, big_y


def _slopes(x: torch.Tensor, y: torch.Tensor, c2: float, mu: float):
    gt = (mu * c2 - x * y + mu * x * x) / (c2 + y * y - mu * x * y)
    gb = (-mu * c2 - x * y - mu * x * x) / (c2 + y * y + mu * x * y)
    return gt, gb


def cone_slopes(
    p_y: torch.Tensor, params: PusherSliderParams, face: torch.Tensor | int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Motion-cone slopes ``(gamma_t, gamma_b)`` of the contact-point velocity ``v_t / v_n``.

    ``gamma_t = (mu c^2 - x_c y + mu x_c^2) / (c^2 + y^2 - mu x_c y)``,
    ``gamma_b = (-mu c^2 - x_c y - mu x_c^2) / (c^2 + y^2 + mu x_c y)`` (spec section 3), with
    ``(x_c, y)`` taken relative to the centre of pressure for a weighted block (spec 7b).

    Args:
        p_y: ``(N,)`` float contact coordinate on the face [m].
        params: model parameters.
        face: face index (int or ``(N,)`` long); matters only for a weighted block.

    Returns:
        ``(gamma_t, gamma_b)``, each ``(N,)``, dimensionless, ``gamma_b < gamma_t``.
    """
    y = check_tensor("p_y", p_y, (None,), floating=True, finite=True)
    k = face if isinstance(face, torch.Tensor) else torch.full(y.shape, int(face), device=y.device)
    x, yy, c2, _, _ = _local_geometry(y, k.long(), params)
    return _slopes(x, yy, c2, params.mu_p)


def stick_threshold(params: PusherSliderParams) -> float:
    """Largest ``|p_y|`` at which a pure normal push sticks (nominal block).

    Where ``gamma_b = 0`` for ``y > 0``: ``y* = mu_p (c^2 + x_c^2) / (-x_c)`` [m]
    (2.854 cm with the defaults). Beyond it the pusher slips toward the face centre.
    """
    if params.weighted:
        raise ValueError("argument 'params': stick_threshold is defined for the nominal block only")
    return params.mu_p * (params.c**2 + params.x_c**2) / (-params.x_c)


def _rates(x: torch.Tensor, u: torch.Tensor, params: PusherSliderParams) -> Derivatives:
    dtype = x.dtype
    theta, p_x, p_y = x[:, 2], x[:, 3], x[:, 4]
    v_n, v_t = u[:, 0], u[:, 1]
    k = u[:, 2].round().long()
    xc, y, c2, big_x, big_y = _local_geometry(p_y, k, params)
    gt, gb = _slopes(xc, y, c2, params.mu_p)

    touching = p_x >= params.x_touch - params.contact_tol
    free = ~touching | (v_n <= 0)
    up = ~free & (v_t > gt * v_n)
    down = ~free & (v_t < gb * v_n)
    stick = ~free & ~up & ~down  # ties on a cone edge count as sticking, as in [A]

    # contact-point velocity w in F_k (zero when free: the slider does not move)
    zero = torch.zeros_like(v_n)
    w_n = torch.where(free, zero, v_n)
    w_t = torch.where(stick, v_t, torch.where(up, gt * v_n, torch.where(down, gb * v_n, zero)))
    d = c2 + xc * xc + y * y
    vf_x = ((c2 + xc * xc) * w_n + xc * y * w_t) / d  # v_F = Q w
    vf_y = (xc * y * w_n + (c2 + y * y) * w_t) / d
    omega = (xc * w_t - y * w_n) / d
    if big_x is not None:
        # Q w is the velocity of the body point at rho; the centre moves by omega z x (0 - rho)
        vf_x = vf_x + omega * big_y
        vf_y = vf_y - omega * big_x
    cb, sb = face_rotation(k, dtype)
    bx, by = _rotate(cb, sb, vf_x, vf_y)
    wx, wy = _rotate(torch.cos(theta), torch.sin(theta), bx, by)  # R(theta) R(beta_k)
    p_x_dot = torch.where(free, v_n, zero)
    p_y_dot = torch.where(free, v_t, v_t - w_t)  # 0 when sticking

    m = torch.full_like(k, int(Mode.STICK))
    m = torch.where(up, int(Mode.SLIDE_UP), m)
    m = torch.where(down, int(Mode.SLIDE_DOWN), m)
    m = torch.where(free, int(Mode.FREE), m)
    rates = torch.stack([wx, wy, omega, p_x_dot, p_y_dot], dim=1)

    if params.switch_costs_step:
        reloc = x[:, 5].round().long() != k
        rates = torch.where(reloc.unsqueeze(1), torch.zeros_like(rates), rates)
        m = torch.where(reloc, int(Mode.RELOCATE), m)
    return Derivatives(rates, m)


def derivatives(
    states: torch.Tensor,
    actions: torch.Tensor,
    params: PusherSliderParams,
    *,
    validate: bool = True,
) -> Derivatives:
    """Mode and time derivatives at the current state, pushing on face ``c_n`` (spec 3, 4).

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        actions: ``(N, 3)`` float ``[m/s, m/s, face]`` (same dtype family and device).
        params: model parameters.
        validate: check shapes, finiteness and face indices (turn off only in hot loops on
            inputs already checked).

    Returns:
        :class:`Derivatives` ``(rates (N, 5), mode (N,) long)``.
    """
    if validate:
        states = check_states(states)
        actions = check_actions(actions, states)
    return _rates(states, actions.to(states.dtype), params)


def mode(
    states: torch.Tensor,
    actions: torch.Tensor,
    params: PusherSliderParams,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Contact mode of each sample: ``(N,)`` long with values of :class:`Mode`."""
    return derivatives(states, actions, params, validate=validate).mode


def _post_step(x: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    cols = list(x.unbind(1))
    if params.wrap_angle:
        cols[2] = wrap_angle(cols[2])
    if params.snap:
        cols[3] = cols[3].clamp(params.p_x_min, params.x_touch)
    if params.clip_py:
        cols[4] = cols[4].clamp(-params.half_side, params.half_side)
    return torch.stack(cols, dim=1)


def step_with_mode(
    states: torch.Tensor,
    actions: torch.Tensor,
    params: PusherSliderParams,
    *,
    validate: bool = True,
) -> StepResult:
    """One explicit-Euler step and its contact mode (spec section 3, "Explicit Euler step").

    1. mode and derivatives at the current state on face ``c_n``; 2. ``s <- s + dt s_dot``
    for the first five coordinates; 3. ``c_c <- c_n``; 4. the post-step projection of spec 5
    (wrap ``s_theta``, clip ``p_x`` to ``[p_x_min, x_touch]``, clip ``p_y`` to ``[-a, a]``, each
    per its switch in ``params``). The block position is not clipped here (see :func:`project`).

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        actions: ``(N, 3)`` float ``[m/s, m/s, face]``.
        params: model parameters.
        validate: check the inputs.

    Returns:
        :class:`StepResult` ``(next_states (N, 6), mode (N,) long)``, dtype/device of ``states``.
    """
    if validate:
        states = check_states(states)
        actions = check_actions(actions, states)
    actions = actions.to(states.dtype)
    rates, m = _rates(states, actions, params)
    nxt = torch.cat([states[:, :5] + params.dt * rates, actions[:, 2:3].round()], dim=1)
    return StepResult(_post_step(nxt, params), m)


def step(
    states: torch.Tensor,
    actions: torch.Tensor,
    params: PusherSliderParams,
    *,
    validate: bool = True,
) -> torch.Tensor:
    """Next states ``(N, 6)`` after one explicit-Euler step (see :func:`step_with_mode`)."""
    return step_with_mode(states, actions, params, validate=validate).next_states
