"""The pushing task as a DP :class:`~ttdp.dp.Problem` (dynamics, reward, projection, grids)."""

from __future__ import annotations

from functools import partial

import torch

from ...dp.problem import Problem
from .dynamics import project, step
from .grids import PusherSliderGrids
from .params import PAPER, PusherSliderParams
from .reward import reward

__all__ = ["DISCOUNT", "OUTSIDE_COST", "make_problem", "outside"]

DISCOUNT = 0.99
"""Per-step discount of the authors' code (spec section 6)."""

OUTSIDE_COST = 40.0
"""Value lost per metre that a step pushes the block centre beyond the domain edge (units of
``V`` per m). The largest overshoot of one step (2.5 mm at 0.1 m/s and 0.025 s) then costs 0.1,
the size of a poor action's advantage, and the slope is 16x the steepest slope of the value
inside the domain (about 2.5 per m with the ``dt`` reward scaling), so leaning on the edge never
pays; see :func:`make_problem`."""


def _step(states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return step(states, actions, params, validate=False)


def _reward(
    states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams
) -> torch.Tensor:
    return reward(states, actions, params, validate=False)


def _project(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return project(states, params, validate=False)


def outside(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    """``(N,)`` float: how far the block centre lies outside the block domain [m] (0 inside;
    the Euclidean distance to the box). An evaluation episode ends as a failure as soon as it
    is positive (spec section 8).

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]`` (not projected).
        params: model parameters (the domain bounds).
    """
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    dx = (x0 - states[:, 0]).clamp_min(0) + (states[:, 0] - x1).clamp_min(0)
    dy = (y0 - states[:, 1]).clamp_min(0) + (states[:, 1] - y1).clamp_min(0)
    return torch.sqrt(dx * dx + dy * dy)


def make_problem(
    grids: PusherSliderGrids,
    params: PusherSliderParams = PAPER,
    *,
    gamma: float = DISCOUNT,
    state_order: tuple[int, ...] | None = None,
    outside_cost: float | None = OUTSIDE_COST,
) -> Problem:
    """The pushing task as a :class:`~ttdp.dp.Problem`.

    Args:
        grids: state grid ``(s_x, s_y, s_theta, p_x, p_y, face)`` and action grid
            ``(v_n, v_t, c_n)``.
        params: model parameters (dynamics, domain, reward configuration).
        gamma: per-step discount.
        state_order: TT order of the state axes (natural order by default).
        outside_cost: value lost per metre that a step pushes the block centre beyond the
            domain (:func:`outside`), on top of the value at the clamped pose; ``None``: next
            states are only clamped. Without it the DP sees the clamped edge as a free wall
            that the block can lean on while it turns, and policies push blocks that start
            near the edge out of the domain.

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
        outside=partial(outside, params=params) if outside_cost is not None else None,
        outside_cost=outside_cost if outside_cost is not None else 0.0,
    )
