"""The pushing task as a DP :class:`~ttdp.dp.Problem` (dynamics, reward, projection, grids)."""

from __future__ import annotations

from functools import partial

import torch

from ...dp.problem import Problem
from .dynamics import project, step
from .grids import PusherSliderGrids
from .params import PAPER, PusherSliderParams
from .reward import reward

__all__ = ["DISCOUNT", "make_problem"]

DISCOUNT = 0.99
"""Per-step discount of the authors' code (spec section 6)."""


def _step(states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return step(states, actions, params, validate=False)


def _reward(
    states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams
) -> torch.Tensor:
    return reward(states, actions, params, validate=False)


def _project(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return project(states, params, validate=False)


def make_problem(
    grids: PusherSliderGrids,
    params: PusherSliderParams = PAPER,
    *,
    gamma: float = DISCOUNT,
    state_order: tuple[int, ...] | None = None,
) -> Problem:
    """The pushing task as a :class:`~ttdp.dp.Problem`.

    Args:
        grids: state grid ``(s_x, s_y, s_theta, p_x, p_y, face)`` and action grid
            ``(v_n, v_t, c_n)``.
        params: model parameters (dynamics, domain, reward configuration).
        gamma: per-step discount.
        state_order: TT order of the state axes (natural order by default).

    Returns:
        A validated :class:`~ttdp.dp.Problem` named ``"pusher_slider"``; value lookups are
        preceded by the spec's projection (clamp the block into the domain, wrap the angle).
    """
    if not isinstance(grids, PusherSliderGrids):
        raise TypeError(f"argument 'grids': expected PusherSliderGrids, got {type(grids).__name__}")
    if not isinstance(params, PusherSliderParams):
        got = type(params).__name__
        raise TypeError(f"argument 'params': expected PusherSliderParams, got {got}")
    return Problem(
        name="pusher_slider",
        state_grid=grids.state,
        action_grid=grids.action,
        step=partial(_step, params=params),
        reward=partial(_reward, params=params),
        gamma=gamma,
        dt=params.dt,
        project=partial(_project, params=params),
        params=params,
        state_order=state_order,
    )
