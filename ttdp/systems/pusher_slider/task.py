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

__all__ = ["DISCOUNT", "DOMAIN_MARGIN", "make_problem", "exits", "clear_of_edge", "grid_params"]

DISCOUNT = 0.99
"""Per-step discount of the authors' code (spec section 6)."""

DOMAIN_MARGIN = 0.02
"""Width [m] of the band inside the block-domain edge that the policy's domain constraint
keeps clear of (:func:`clear_of_edge`). The constraint holds in the model that trained the
policy; a policy that rides the domain edge leaves it in any other simulator: in MuJoCo, 10 of
1,000 full-domain starts of the ``quick`` policy drifted out that way (``docs/mujoco.md``). In
the model the 2 cm band leaves that policy's results as they were (1,000 starts per set: 100 %
primary success on both, strict 100 % / 99.8 %, median final error 3.6 mm)."""

def _step(states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return step(states, actions, params, validate=False)


def _reward(
    states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams
) -> torch.Tensor:
    return reward(states, actions, params, validate=False)


def _project(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    return project(states, params, validate=False)


def grid_params(grids: PusherSliderGrids, params: PusherSliderParams) -> PusherSliderParams:
    """``params`` with the block domain widened to the extent of the grid (its margin): the
    domain the DP's projection clamps to (the evaluation domain stays that of ``params``)."""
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


def clear_of_edge(states: torch.Tensor, next_states: torch.Tensor, params: PusherSliderParams,
                  margin: float) -> torch.Tensor:
    """``(N,)`` bool: a step keeps the block clear of the domain edge.

    True when the next block centre is inside the block domain of ``params`` shrunk by
    ``margin`` on every side, or, for a step that starts in that band, inside the domain and on
    neither axis deeper in the band than before (so a block that starts in the band may stay
    or leave it inward, and a pusher moving away from the block is always allowed). With
    ``margin = 0`` this is ``~exits(next_states)``.

    Args:
        states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``, the current states.
        next_states: ``(N, 6)`` their successors (not projected).
        params: model parameters (the domain bounds).
        margin: band width [m], ``>= 0``.
    """
    lo = states.new_tensor([params.s_x_bounds[0], params.s_y_bounds[0]]) + margin
    hi = states.new_tensor([params.s_x_bounds[1], params.s_y_bounds[1]]) - margin

    def depth(x: torch.Tensor) -> torch.Tensor:
        return torch.maximum(lo - x[:, :2], x[:, :2] - hi).clamp_min(0.0)

    d0, d1 = depth(states), depth(next_states)
    inner = (d1 == 0).all(dim=1)
    return ~exits(next_states, params) & (inner | (d1 <= d0).all(dim=1))


def make_problem(
    grids: PusherSliderGrids,
    params: PusherSliderParams = PAPER,
    *,
    gamma: float = DISCOUNT,
    state_order: tuple[int, ...] | None = None,
    margin: float = DOMAIN_MARGIN,
) -> Problem:
    """The pushing task as a :class:`~ttdp.dp.Problem`.

    Args:
        grids: state grid ``(s_x, s_y, s_theta, p_x, p_y, face)`` and action grid
            ``(v_n, v_t, c_n)``.
        params: model parameters (dynamics, domain, reward configuration).
        gamma: per-step discount.
        state_order: TT order of the state axes (natural order by default).
        margin: width [m] of the band inside the domain edge that admissible actions keep
            clear of (:func:`clear_of_edge`; 0: only the domain itself).

    Returns:
        A validated :class:`~ttdp.dp.Problem` named ``"pusher_slider"``; value lookups are
        preceded by the spec's projection (clamp the block into the extent of the grid, wrap
        the angle). Its ``exits`` marks steps that leave the block domain of ``params``; the
        policy never takes them, nor steps into the ``margin`` band
        (:meth:`~ttdp.dp.Problem.admissible`). A grid with a
        ``block_margin`` lets the DP see past the domain edge instead of a clamped wall.
    """
    if not isinstance(grids, PusherSliderGrids):
        raise TypeError(f"argument 'grids': expected PusherSliderGrids, got {type(grids).__name__}")
    if not isinstance(params, PusherSliderParams):
        got = type(params).__name__
        raise TypeError(f"argument 'params': expected PusherSliderParams, got {got}")
    ok = isinstance(margin, (int, float)) and not isinstance(margin, bool)
    half = min(params.s_x_bounds[1] - params.s_x_bounds[0],
               params.s_y_bounds[1] - params.s_y_bounds[0]) / 2
    if not (ok and 0.0 <= margin < half):
        raise ValueError(f"argument 'margin': expected a number in [0, {half:g}) m, got {margin!r}")
    return Problem(
        name="pusher_slider",
        state_grid=grids.state,
        action_grid=grids.action,
        step=partial(_step, params=params),
        reward=partial(_reward, params=params),
        gamma=gamma,
        dt=params.dt,
        project=partial(_project, params=grid_params(grids, params)),
        params=params,
        state_order=state_order,
        exits=partial(exits, params=params),
        keep=partial(clear_of_edge, params=params, margin=float(margin)),
    )
