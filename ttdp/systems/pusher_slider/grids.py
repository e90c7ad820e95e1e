"""State and action grids of the pushing task: the paper's sizes and smaller named presets.

State axes (TT order): ``s_x, s_y, s_theta`` (periodic on ``[-pi, pi)``), ``p_x, p_y``,
``face`` (discrete 0..3). Action axes: ``v_n, v_t, c_n`` (discrete 0..3). Ranges come from
:class:`~ttdp.systems.pusher_slider.params.PusherSliderParams` (spec sections 1 and 11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...tt.grid import Axis, Grid
from .params import PAPER, PusherSliderParams

__all__ = [
    "STATE_NAMES",
    "ACTION_NAMES",
    "FACES",
    "PusherSliderGrids",
    "make_grids",
    "PAPER_GRID",
    "QUICK_GRID",
    "TINY_GRID",
    "GRID_PRESETS",
    "get_grids",
]

STATE_NAMES = ("s_x", "s_y", "s_theta", "p_x", "p_y", "face")
ACTION_NAMES = ("v_n", "v_t", "c_n")
FACES = (0.0, 1.0, 2.0, 3.0)


@dataclass(frozen=True)
class PusherSliderGrids:
    """A named pair of grids for the pushing problem.

    Attributes:
        name: preset name.
        state: 6-axis state grid ``(s_x, s_y, s_theta, p_x, p_y, face)``.
        action: 3-axis action grid ``(v_n, v_t, c_n)``.
    """

    name: str
    state: Grid
    action: Grid

    @property
    def joint(self) -> Grid:
        """State grid followed by the action grid (9 axes), e.g. for an advantage TT."""
        return self.state + self.action


def make_grids(
    name: str,
    *,
    n_block: int,
    n_theta: int,
    n_px: int,
    n_py: int,
    n_vn: int,
    n_vt: int,
    params: PusherSliderParams = PAPER,
) -> PusherSliderGrids:
    """Uniform, monotone grids over the domain of ``params`` (faces exact).

    Args:
        name: preset name.
        n_block: nodes on each of ``s_x`` and ``s_y``.
        n_theta: nodes on the periodic ``s_theta`` axis ``[-pi, pi)``.
        n_px: nodes on ``p_x`` in ``[p_x_min, x_touch]`` (both ends are nodes).
        n_py: nodes on ``p_y`` in ``[-a, a]``.
        n_vn: nodes on ``v_n`` in ``v_n_bounds``.
        n_vt: nodes on ``v_t`` in ``v_t_bounds``.
        params: model parameters giving the ranges.

    Returns:
        :class:`PusherSliderGrids`.
    """
    a = params.half_side
    state = Grid.of(
        Axis.uniform(*params.s_x_bounds, n_block, name="s_x"),
        Axis.uniform(*params.s_y_bounds, n_block, name="s_y"),
        Axis.uniform(-math.pi, math.pi, n_theta, name="s_theta", periodic=True),
        Axis.uniform(params.p_x_min, params.x_touch, n_px, name="p_x"),
        Axis.uniform(-a, a, n_py, name="p_y"),
        Axis.discrete(FACES, name="face"),
    )
    action = Grid.of(
        Axis.uniform(*params.v_n_bounds, n_vn, name="v_n"),
        Axis.uniform(*params.v_t_bounds, n_vt, name="v_t"),
        Axis.discrete(FACES, name="c_n"),
    )
    return PusherSliderGrids(name, state, action)


PAPER_GRID = make_grids("paper", n_block=200, n_theta=200, n_px=200, n_py=200, n_vn=50, n_vt=50)
"""The paper's sizes: 200 nodes per continuous state axis, 50 per continuous action axis.
With 50 nodes on ``[-0.1, 0.1]`` the ``v_t`` axis has no node at 0 (as in the paper)."""

QUICK_GRID = make_grids("quick", n_block=51, n_theta=48, n_px=8, n_py=17, n_vn=11, n_vt=11)
"""For runs of minutes: 2 cm block spacing, 7.5 deg angle spacing, nodes at 0 on ``s_x, s_y,
s_theta, p_y, v_t``; ``p_x`` spacing 5 mm (two Euler steps of the fastest approach)."""

TINY_GRID = make_grids("tiny", n_block=11, n_theta=12, n_px=4, n_py=5, n_vn=5, n_vt=5)
"""For smoke tests under a minute (coarse: 10 cm, 30 deg)."""

GRID_PRESETS: dict[str, PusherSliderGrids] = {
    g.name: g for g in (PAPER_GRID, QUICK_GRID, TINY_GRID)
}


def get_grids(name: str) -> PusherSliderGrids:
    """Named grid preset: ``"paper"``, ``"quick"`` or ``"tiny"``."""
    try:
        return GRID_PRESETS[name]
    except KeyError:
        raise ValueError(
            f"argument 'name': expected one of {sorted(GRID_PRESETS)}, got {name!r}"
        ) from None
