"""Reinforcement-learning interface of the pushing task (for Stable-Baselines3 and the like).

The task seen by an RL agent is the DP's: the paper's stage reward scaled by ``dt`` (as the
DP's backup, :class:`~ttdp.dp.RewardScaling` ``DT``), 50 s episodes, the same dynamics. Only
the encodings differ, because SB3 takes neither ``Tuple`` actions nor raw angles well:

- observation: :func:`observe`, ``(N, 6)`` states -> ``(N, OBS_DIM)`` float in ``[-1, 1]``;
- actions: :class:`BoxActions` (``Box(3)`` in ``[-1, 1]``, the face the nearest of 0..3 to a
  continuous value) or :class:`GridActions` (``Discrete(n)`` over an action grid, e.g. the
  ``quick`` preset's: exactly the choices the DP has).

Leaving the block domain ends the episode. The DP never sees an exit: its value lookups clamp
the block into the domain (:func:`~ttdp.systems.pusher_slider.project`). With ``on_exit=
"bootstrap"`` (default) an exit is therefore reported as a truncation whose final observation is
that of the projected state, so a learner bootstraps from the clamped state as the DP does;
with ``"terminate"`` it is a plain termination (with the non-positive reward, leaving early then
*pays*, which teaches an agent to leave).

This module imports neither gymnasium nor SB3; the env factories of :mod:`ttdp.sim.rl_envs`
load them on first use (the ``gym`` / ``rl`` extras).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch

from ..systems.pusher_slider.dynamics import check_states
from ..systems.pusher_slider.grids import FACES, QUICK_GRID
from ..systems.pusher_slider.params import PAPER, PusherSliderParams
from ..tt.grid import Grid
from .rollout import Policy

__all__ = [
    "OBS_DIM",
    "OnExit",
    "observe",
    "BoxActions",
    "GridActions",
    "ActionCodec",
    "sb3_policy",
]

OBS_DIM = 10
"""``[s_x, s_y, sin s_theta, cos s_theta, p_x, p_y, onehot(face) x 4]`` (positions scaled)."""

OnExit = Literal["bootstrap", "terminate"]


def _unit(x: torch.Tensor, lo: float, hi: float) -> torch.Tensor:
    return (2.0 * (x - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0)


def observe(
    states: torch.Tensor, params: PusherSliderParams = PAPER, *, validate: bool = True
) -> torch.Tensor:
    """Normalised observations of states.

    Block position and pusher coordinates are mapped affinely from their domains onto
    ``[-1, 1]`` (and clamped there), the angle enters as ``(sin, cos)`` (no cut at ``pi``) and
    the face one-hot.

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters giving the domains.
        validate: check the input.

    Returns:
        ``(N, OBS_DIM)`` float, dtype/device of ``states``.
    """
    x = check_states(states) if validate else states
    a = params.half_side
    face = torch.nn.functional.one_hot(x[:, 5].round().long().clamp(0, 3), 4).to(x.dtype)
    cols = [
        _unit(x[:, 0], *params.s_x_bounds),
        _unit(x[:, 1], *params.s_y_bounds),
        torch.sin(x[:, 2]),
        torch.cos(x[:, 2]),
        _unit(x[:, 3], params.p_x_min, params.x_touch),
        _unit(x[:, 4], -a, a),
    ]
    return torch.cat([torch.stack(cols, dim=1), face], dim=1)


@dataclass(frozen=True)
class BoxActions:
    """Continuous action ``a in [-1, 1]^3`` -> ``[v_n, v_t, c_n]``.

    ``v_n, v_t`` map affinely onto their bounds; the face is the nearest of ``0..3`` to
    ``1.5 (a_3 + 1)`` (so each face owns a quarter of ``[-1, 1]``).

    Attributes:
        params: model parameters (speed bounds).
    """

    params: PusherSliderParams = PAPER

    kind = "box"

    def decode(self, actions: torch.Tensor) -> torch.Tensor:
        """``(N, 3)`` float in ``[-1, 1]`` (clipped) -> ``(N, 3)`` ``[m/s, m/s, face]``."""
        if not isinstance(actions, torch.Tensor) or actions.ndim != 2 or actions.shape[1] != 3:
            got = tuple(actions.shape) if isinstance(actions, torch.Tensor) else type(actions)
            raise ValueError(f"argument 'actions': expected shape (N, 3), got {got}")
        a = actions.to(torch.float64 if not actions.is_floating_point() else actions.dtype)
        if not bool(torch.isfinite(a).all()):
            raise ValueError("argument 'actions': expected finite values")
        a = a.clamp(-1.0, 1.0)
        p = self.params
        (n0, n1), (t0, t1) = p.v_n_bounds, p.v_t_bounds
        v_n = n0 + 0.5 * (a[:, 0] + 1.0) * (n1 - n0)
        v_t = t0 + 0.5 * (a[:, 1] + 1.0) * (t1 - t0)
        face = torch.round(1.5 * (a[:, 2] + 1.0)).clamp(0, len(FACES) - 1)
        return torch.stack([v_n, v_t, face], dim=1)

    def encode(self, actions: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`decode` on its range: ``(N, 3)`` physical -> ``(N, 3)`` in
        ``[-1, 1]`` (faces to the centre of their quarter)."""
        p = self.params
        (n0, n1), (t0, t1) = p.v_n_bounds, p.v_t_bounds
        return torch.stack(
            [
                2.0 * (actions[:, 0] - n0) / (n1 - n0) - 1.0,
                2.0 * (actions[:, 1] - t0) / (t1 - t0) - 1.0,
                actions[:, 2].round() / 1.5 - 1.0,
            ],
            dim=1,
        )


@dataclass(frozen=True, eq=False)
class GridActions:
    """Flat index over an action grid ``(v_n, v_t, c_n)`` -> the grid point (C order).

    Attributes:
        grid: 3-axis action grid, e.g. ``QUICK_GRID.action`` (any node sets; sizes from it).
    """

    grid: Grid = QUICK_GRID.action

    kind = "grid"

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid) or self.grid.d != 3:
            raise ValueError(
                f"argument 'grid': expected a 3-axis action Grid (v_n, v_t, c_n), got {self.grid!r}"
            )

    @property
    def n(self) -> int:
        """Number of discrete actions, ``prod(grid.shape)``."""
        return math.prod(self.grid.shape)

    def decode(self, index: torch.Tensor) -> torch.Tensor:
        """``(N,)`` integer indices in ``[0, n)`` -> ``(N, 3)`` float64 ``[m/s, m/s, face]``."""
        if not isinstance(index, torch.Tensor) or index.ndim != 1:
            got = tuple(index.shape) if isinstance(index, torch.Tensor) else type(index).__name__
            raise ValueError(f"argument 'index': expected shape (N,), got {got}")
        if index.is_floating_point():
            if not bool((index == index.round()).all()):
                raise ValueError("argument 'index': expected integer values")
        idx = index.long()
        if bool(((idx < 0) | (idx >= self.n)).any()):
            raise ValueError(f"argument 'index': entries must lie in [0, {self.n})")
        multi = torch.stack(torch.unravel_index(idx, self.grid.shape), dim=1)
        return self.grid.values(multi, dtype=torch.float64)

    def encode(self, actions: torch.Tensor) -> torch.Tensor:
        """``(N, 3)`` physical actions -> ``(N,)`` long index of the nearest grid point."""
        multi = self.grid.nearest_indices(actions.to(torch.float64))
        strides = torch.tensor(
            [math.prod(self.grid.shape[k + 1 :]) for k in range(3)], device=multi.device
        )
        return (multi * strides).sum(dim=1)


ActionCodec = BoxActions | GridActions


def sb3_policy(
    model: Any, codec: ActionCodec, params: PusherSliderParams = PAPER
) -> Policy:
    """A :data:`~ttdp.sim.Policy` ``(N, 6) -> (N, 3)`` from a trained SB3 model.

    The model's deterministic action for :func:`observe` of the states, decoded by ``codec``;
    so an SB3 agent is evaluated by the very rollout that evaluates the DP policy.

    Args:
        model: anything with SB3's ``predict(obs (N, OBS_DIM) float32, deterministic=True)``.
        codec: the action encoding the model was trained with.
        params: model parameters of the observation normalisation.
    """

    def policy(states: torch.Tensor) -> torch.Tensor:
        obs = observe(states, params).to(torch.float32).cpu().numpy()
        act, _ = model.predict(obs, deterministic=True)
        a = torch.as_tensor(np.asarray(act))
        u = codec.decode(a.reshape(-1) if codec.kind == "grid" else a.reshape(-1, 3))
        return u.to(device=states.device, dtype=states.dtype)

    return policy
