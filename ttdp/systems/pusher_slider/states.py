"""Pusher-slider states outside the mechanics: their checks, the DP-side projection onto the
domain (and the same as data, for deployed policy files) and the external disturbance.

State ``(N, 6)``: ``[s_x, s_y, s_theta, p_x, p_y, c_c]`` in ``[m, m, rad, m, m, face]``; action
``(N, 3)``: ``[v_n, v_t, c_n]`` in ``[m/s, m/s, face]`` (see
:mod:`ttdp.systems.pusher_slider.dynamics` and ``docs/pusher_slider.md``; "spec section N"
refers to its numbered sections). Batched, pure torch, device and dtype of ``states``.
"""

from __future__ import annotations

import math

import torch

from ..._validate import check_tensor
from ..angles import wrap_angle
from .params import PusherSliderParams

__all__ = ["STATE_DIM", "ACTION_DIM", "check_states", "check_actions", "project",
           "projection_spec", "disturb"]

STATE_DIM = 6
ACTION_DIM = 3
_FACE_TOL = 1e-6


# ----- validation -----------------------------------------------------------------------------
def _check_faces(name: str, col: int, x: torch.Tensor) -> torch.Tensor:
    f = x[:, col]
    bad = ((f - f.round()).abs() > _FACE_TOL) | (f < -_FACE_TOL) | (f > 3 + _FACE_TOL)
    if bool(bad.any()):
        i = int(bad.nonzero()[0, 0])
        raise ValueError(
            f"argument '{name}': column {col} must be a face index in {{0, 1, 2, 3}}, "
            f"got {f[i].item()!r} at row {i}"
        )
    return f.round().long()


def check_states(states: object) -> torch.Tensor:
    """Validate ``states``: ``(N, 6)`` floating, finite, face column in ``{0, 1, 2, 3}``."""
    x = check_tensor("states", states, (None, STATE_DIM), floating=True, finite=True)
    _check_faces("states", 5, x)
    return x


def check_actions(actions: object, states: torch.Tensor) -> torch.Tensor:
    """Validate ``actions``: ``(N, 3)`` floating, finite, same N and device as ``states``."""
    u = check_tensor("actions", actions, (states.shape[0], ACTION_DIM), floating=True, finite=True)
    if u.device != states.device:
        raise ValueError(
            f"argument 'actions': expected device {states.device} (that of 'states'), "
            f"got {u.device}"
        )
    _check_faces("actions", 2, u)
    return u


# ----- projection and disturbance -------------------------------------------------------------
def project(
    states: torch.Tensor, params: PusherSliderParams, *, validate: bool = True
) -> torch.Tensor:
    """DP-side projection onto the state domain before value lookups (spec section 5).

    Clamps ``(s_x, s_y)`` to the block domain, wraps ``s_theta`` to ``[-pi, pi)`` (or clamps it
    to ``[-pi, pi]`` when ``params.wrap_angle`` is off, as the authors' clamped lookups do),
    clips ``p_x`` to ``[p_x_min, x_touch]`` and ``p_y`` to ``[-a, a]``. The face is kept.

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters.
        validate: check the input.

    Returns:
        ``(N, 6)`` projected states.
    """
    x = check_states(states) if validate else states
    theta = wrap_angle(x[:, 2]) if params.wrap_angle else x[:, 2].clamp(-math.pi, math.pi)
    return torch.stack(
        [
            x[:, 0].clamp(*params.s_x_bounds),
            x[:, 1].clamp(*params.s_y_bounds),
            theta,
            x[:, 3].clamp(params.p_x_min, params.x_touch),
            x[:, 4].clamp(-params.half_side, params.half_side),
            x[:, 5],
        ],
        dim=1,
    )


def projection_spec(params: PusherSliderParams) -> list[dict]:
    """:func:`project` as data, one entry per state axis (the format of
    :mod:`ttdp.runtime.projection`), so a deployed policy file can apply it without code.

    Returns:
        Six dicts ``{"op": "clamp" | "wrap" | "none", ...}`` in state order.
    """
    theta = ({"op": "wrap", "lo": -math.pi, "period": 2.0 * math.pi} if params.wrap_angle
             else {"op": "clamp", "lo": -math.pi, "hi": math.pi})
    return [
        {"op": "clamp", "lo": params.s_x_bounds[0], "hi": params.s_x_bounds[1]},
        {"op": "clamp", "lo": params.s_y_bounds[0], "hi": params.s_y_bounds[1]},
        theta,
        {"op": "clamp", "lo": params.p_x_min, "hi": params.x_touch},
        {"op": "clamp", "lo": -params.half_side, "hi": params.half_side},
        {"op": "none"},
    ]


def disturb(
    states: torch.Tensor,
    params: PusherSliderParams,
    q_dist: tuple[float, float, float] = (0.1, 0.03, math.pi / 2),
    *,
    absolute: bool = False,
    mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """External disturbance of spec section 7(c).

    Default (additive, world frame): ``(s_x, s_y, s_theta) += q_dist`` with ``s_theta`` wrapped
    (if ``params.wrap_angle``); ``absolute=True`` moves the block to the pose ``q_dist`` instead.
    The pusher is knocked off: ``p_x <- p_x_min``; ``p_y`` and ``c_c`` are kept.

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters.
        q_dist: ``(dx [m], dy [m], dtheta [rad])``.
        absolute: use ``q_dist`` as the absolute block pose.
        mask: optional ``(N,)`` bool; only rows where it is true are disturbed.

    Returns:
        ``(N, 6)`` disturbed states (a new tensor).
    """
    x = check_states(states)
    q = torch.tensor([float(v) for v in q_dist], dtype=x.dtype, device=x.device)
    if q.shape != (3,) or not bool(torch.isfinite(q).all()):
        raise ValueError(f"argument 'q_dist': expected three finite numbers, got {q_dist!r}")
    pose = q.expand(x.shape[0], 3) if absolute else x[:, :3] + q
    theta = wrap_angle(pose[:, 2]) if params.wrap_angle else pose[:, 2]
    out = torch.cat(
        [pose[:, :2], theta[:, None], torch.full_like(x[:, 3:4], params.p_x_min), x[:, 4:]], dim=1
    )
    if mask is not None:
        mask = check_tensor("mask", mask, (x.shape[0],))
        if mask.dtype != torch.bool:
            raise TypeError(f"argument 'mask': expected a bool tensor, got dtype {mask.dtype}")
        out = torch.where(mask.unsqueeze(1), out, x)
    return out
