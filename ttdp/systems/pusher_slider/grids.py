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
    "block_nodes",
    "PAPER_GRID",
    "QUICK_GRID",
    "TINY_GRID",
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


def block_nodes(lo: float, hi: float, n: int, stretch: float = 0.0) -> tuple[float, ...]:
    """``n`` increasing nodes on ``[lo, hi]`` (a domain symmetric about 0), graded toward 0.

    ``x = hi sinh(stretch u) / sinh(stretch)`` for ``u`` uniform on ``[-1, 1]``: the spacing
    near the target is ``stretch / sinh(stretch)`` times the uniform one and grows toward the
    edges (``stretch = 3``: 0.30x at the centre, 3.0x at the edges). ``stretch = 0`` is uniform.
    With ``n`` odd, 0 is a node.

    Args:
        lo, hi: the range [m], ``lo = -hi``; n: nodes (>= 2); stretch: grading (>= 0).

    Returns:
        The nodes, strictly increasing, with ``lo`` and ``hi`` exact.
    """
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > 0 and abs(lo + hi) <= 1e-12 * hi):
        raise ValueError(f"arguments 'lo', 'hi': expected a range [-h, h], got [{lo}, {hi}]")
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise ValueError(f"argument 'n': expected an int >= 2, got {n!r}")
    if not (math.isfinite(stretch) and stretch >= 0):
        raise ValueError(f"argument 'stretch': expected a finite number >= 0, got {stretch!r}")
    us = [-1.0 + 2.0 * k / (n - 1) for k in range(n)]
    if stretch == 0:
        xs = [hi * u for u in us]
    else:
        xs = [hi * math.sinh(stretch * u) / math.sinh(stretch) for u in us]
    if n % 2 == 1:
        xs[n // 2] = 0.0
    xs[0], xs[-1] = lo, hi
    return tuple(xs)


def make_grids(
    name: str,
    *,
    n_block: int,
    n_theta: int,
    n_px: int,
    n_py: int,
    n_vn: int,
    n_vt: int,
    block_margin: float = 0.0,
    block_stretch: float = 0.0,
    params: PusherSliderParams = PAPER,
) -> PusherSliderGrids:
    """Monotone grids over the domain of ``params`` (faces exact).

    Args:
        name: preset name.
        n_block: nodes on each of ``s_x`` and ``s_y``.
        n_theta: nodes on the periodic ``s_theta`` axis ``[-pi, pi)``.
        n_px: nodes on ``p_x`` in ``[p_x_min, x_touch]`` (both ends are nodes).
        n_py: nodes on ``p_y`` in ``[-a, a]``.
        n_vn: nodes on ``v_n`` in ``v_n_bounds``.
        n_vt: nodes on ``v_t`` in ``v_t_bounds``.
        block_margin: the ``s_x, s_y`` axes reach this far [m] beyond the block domain, so
            that the DP sees what lies past the edge (the task charges for it, see
            :func:`~ttdp.systems.pusher_slider.task.make_problem`) instead of a clamped wall.
        block_stretch: grading of the ``s_x, s_y`` nodes toward the target (see
            :func:`block_nodes`; 0: uniform): the policy's final precision is set by the
            spacing of the nodes around the target.
        params: model parameters giving the ranges.

    Returns:
        :class:`PusherSliderGrids`.
    """
    a = params.half_side
    if not (math.isfinite(block_margin) and block_margin >= 0):
        raise ValueError(f"argument 'block_margin': expected a number >= 0, got {block_margin!r}")

    def block(bounds: tuple[float, float], axis: str) -> Axis:
        lo, hi = bounds[0] - block_margin, bounds[1] + block_margin
        if block_stretch == 0 and block_margin == 0:
            return Axis.uniform(lo, hi, n_block, name=axis)
        return Axis.from_nodes(block_nodes(lo, hi, n_block, block_stretch), name=axis)

    state = Grid.of(
        block(params.s_x_bounds, "s_x"),
        block(params.s_y_bounds, "s_y"),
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


PAPER_GRID = make_grids(
    "paper", n_block=201, n_theta=200, n_px=8, n_py=200, n_vn=50, n_vt=50, block_margin=0.12,
)
"""The paper's sizes: 200 nodes on ``s_theta`` and ``p_y``, 201 on ``s_x, s_y`` (uniform over
the domain and a 12 cm margin, 6.2 mm apart; the odd count puts a node on the target), 50 per
continuous action axis (``v_t`` then has no node at 0, as in the paper). ``p_x`` keeps the
8 nodes of ``quick`` (5 mm, two Euler steps of the fastest approach): it only changes in free
motion, and with 200 nodes its contact node (where the pushing happens) held 1/200 of the grid,
a slice the value crosses could not see (0 % success at iterations 5-25)."""

QUICK_GRID = make_grids(
    "quick", n_block=63, n_theta=48, n_px=8, n_py=17, n_vn=11, n_vt=11,
    block_margin=0.12, block_stretch=3.0,
)
"""For runs of minutes. ``s_x, s_y`` on ``[-0.62, 0.62]`` (the domain and a 12 cm margin, so the
DP sees past the edge) with nodes graded toward the target: 6 mm spacing at the target (the
policy's final precision follows it: 17 mm median final error with uniform 2 cm nodes, 5 mm with
these), 5 cm at the edges, no node within one step of the domain edge. 7.5 deg angle spacing,
nodes at 0 on ``s_x, s_y, s_theta, p_y, v_t``; ``p_x`` spacing 5 mm (two Euler steps of the
fastest approach)."""

TINY_GRID = make_grids("tiny", n_block=11, n_theta=12, n_px=4, n_py=5, n_vn=5, n_vt=5)
"""For smoke tests under a minute (coarse: 10 cm, 30 deg)."""
