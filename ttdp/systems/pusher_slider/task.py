"""The pushing task as a DP :class:`~ttdp.dp.Problem` (dynamics, reward, projection, grids)."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import torch

from ...dp.problem import Problem
from .dynamics import project, step
from .grids import PusherSliderGrids
from .params import PAPER, PusherSliderParams
from .reward import reward

__all__ = ["DISCOUNT", "make_problem", "exits"]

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


def _grid_params(grids: PusherSliderGrids, params: PusherSliderParams) -> PusherSliderParams:
    """``params`` with the block domain widened to the extent of the grid (its margin)."""
    sx, sy = grids.state.axes[0], grids.state.axes[1]
    return replace(params, s_x_bounds=(sx.lo, sx.hi), s_y_bounds=(sy.lo, sy.hi))


def exits(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    """``(N,)`` bool: the block centre is outside the closed block domain of ``params`` (an
    evaluation episode ends there as a failure, spec section 8).

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]`` (not projected).
        params: model parameters (the domain bounds).
    """
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    sx, sy = states[:, 0], states[:, 1]
    return (sx < x0) | (sx > x1) | (sy < y0) | (sy > y1)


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
        preceded by the spec's projection (clamp the block into the extent of the grid, wrap
        the angle). Its ``exits`` marks steps that leave the block domain of ``params``; the
        policy never takes them (:meth:`~ttdp.dp.Problem.admissible`). A grid with a
        ``block_margin`` lets the DP see past the domain edge instead of a clamped wall.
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
        project=partial(_project, params=_grid_params(grids, params)),
        params=params,
        state_order=state_order,
        exits=partial(exits, params=params),
    )
