"""Drawing primitives for the pusher-slider: block, pusher, target, axes (matplotlib, lazy).

The block is drawn as its square outline with an orientation marker: a thick edge on face 0
(``x_B = -a``, the side pushed toward ``+x_B``) and a line from the centre to the middle of the
opposite side (the body ``+x`` axis), so that ``theta = 0`` points right. Lengths are in metres
and drawn to scale.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

__all__ = [
    "SceneParams",
    "block_outline",
    "pusher_position",
    "draw_block",
    "draw_pusher",
    "draw_target",
    "draw_scene",
    "setup_axes",
    "new_figure",
    "save_figure",
    "atomic_output",
    "render_rgb",
]

FACE_COLOUR = "black"


class SceneParams(Protocol):
    """The geometry a pushing scene is drawn from (e.g. a ``SceneParams``); ``viz``
    reads these attributes only, so it needs no import of the system that defines them.

    Attributes:
        half_side: block half side [m]. x_touch: pusher x when touching [m] (face frame).
        s_x_bounds, s_y_bounds: block domain [m]. dt: time step [s].
    """

    half_side: float
    x_touch: float
    s_x_bounds: tuple[float, float]
    s_y_bounds: tuple[float, float]
    dt: float


def _state_np(state: Any) -> np.ndarray:
    x = (
        state.detach().cpu().double().numpy()
        if isinstance(state, torch.Tensor)
        else np.asarray(state, dtype=float)
    )
    x = x.reshape(-1)
    if x.shape != (6,) or not np.all(np.isfinite(x)):
        raise ValueError(
            f"argument 'state': expected 6 finite numbers [m, m, rad, m, m, face], got {x}"
        )
    return x


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def block_outline(state: Any, params: SceneParams) -> np.ndarray:
    """Closed outline of the block, ``(5, 2)`` world points [m] (corners CCW from (-a, -a))."""
    x = _state_np(state)
    a = params.half_side
    corners = np.array([[-a, -a], [a, -a], [a, a], [-a, a], [-a, -a]])
    return corners @ _rot(x[2]).T + x[:2]


def pusher_position(state: Any, params: SceneParams) -> np.ndarray:
    """World position of the pusher centre, ``(2,)`` [m]."""
    x = _state_np(state)
    k = int(round(x[5]))
    return x[:2] + _rot(x[2] + k * np.pi / 2) @ x[3:5]


def draw_block(
    ax: Any,
    state: Any,
    params: SceneParams,
    *,
    color: str | tuple = "tab:blue",
    alpha: float = 1.0,
    lw: float = 1.5,
    fill: bool = False,
    marker: bool = True,
    zorder: float = 2.0,
) -> list:
    """Draw the block outline (and orientation marker) of ``state`` on ``ax``; returns artists."""
    x = _state_np(state)
    pts = block_outline(x, params)
    arts = []
    if fill:
        arts += ax.fill(pts[:, 0], pts[:, 1], color=color, alpha=0.25 * alpha, lw=0, zorder=zorder)
    arts += ax.plot(pts[:, 0], pts[:, 1], color=color, alpha=alpha, lw=lw, zorder=zorder)
    if marker:
        # face 0 is the segment from corner (-a, a) to (-a, -a) (last two outline points)
        arts += ax.plot(
            pts[3:5, 0],
            pts[3:5, 1],
            color=FACE_COLOUR,
            alpha=alpha,
            lw=2.2 * lw,
            solid_capstyle="butt",
            zorder=zorder + 0.1,
        )
        tip = x[:2] + _rot(x[2]) @ np.array([params.half_side, 0.0])
        arts += ax.plot(
            [x[0], tip[0]], [x[1], tip[1]], color=color, alpha=alpha, lw=lw, zorder=zorder
        )
    return arts


def draw_pusher(
    ax: Any,
    state: Any,
    params: SceneParams,
    *,
    color: str | tuple = "tab:red",
    alpha: float = 1.0,
    ms: float = 6.0,
    zorder: float = 5.0,
) -> list:
    """Draw the pusher centre as a round marker of ``ms`` points (enlarged: ``r_p`` = 5 mm
    would be about a pixel at the usual scale)."""
    p = pusher_position(state, params)
    return ax.plot(
        [p[0]],
        [p[1]],
        ls="none",
        marker="o",
        ms=ms,
        mfc=color,
        mec="black",
        mew=0.6,
        alpha=alpha,
        zorder=zorder,
    )


def draw_target(ax: Any, params: SceneParams, *, color: str = "0.35") -> list:
    """Draw the goal pose ``(0, 0, 0)`` as a dashed block outline with a cross at the centre."""
    goal = np.array([0.0, 0.0, 0.0, params.x_touch, 0.0, 0.0])
    pts = block_outline(goal, params)
    arts = ax.plot(pts[:, 0], pts[:, 1], ls="--", color=color, lw=1.2, zorder=1.0)
    arts += ax.plot(pts[3:5, 0], pts[3:5, 1], ls="--", color=color, lw=2.6, zorder=1.0)
    arts += ax.plot([0], [0], marker="+", color=color, ms=10, mew=1.5, zorder=1.0)
    return arts


def draw_scene(ax: Any, state: Any, params: SceneParams, *, color: str = "tab:blue") -> list:
    """Target, block and pusher of one state."""
    return (
        draw_target(ax, params)
        + draw_block(ax, state, params, color=color, fill=True)
        + draw_pusher(ax, state, params)
    )


def setup_axes(
    ax: Any, params: SceneParams, *, margin: float = 0.08, title: str | None = None
) -> None:
    """Equal-aspect axes over the block domain (plus a margin) with the domain box drawn."""
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    ax.set_xlim(x0 - margin, x1 + margin)
    ax.set_ylim(y0 - margin, y1 + margin)
    ax.set_aspect("equal")
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.7", lw=0.8, zorder=0.5)
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)


def new_figure(size: tuple[float, float] = (6.0, 6.0), dpi: int = 100) -> tuple[Any, Any]:
    """A figure with an Agg canvas (no pyplot, no global backend change) and one axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    return fig, ax


def atomic_output(path: str | os.PathLike, write: Any) -> Path:
    """Call ``write(tmp_path)`` on a temp file next to ``path``, then ``os.replace`` it there.

    The temp file keeps the suffix of ``path`` (writers choose the format by it) and gets the
    usual permissions (``0o666`` less the umask) instead of ``mkstemp``'s private ``0o600``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def save_figure(fig: Any, path: str | os.PathLike, **kwargs: Any) -> Path:
    """Save ``fig`` atomically (temp file in the same folder, then ``os.replace``)."""
    opts = {"bbox_inches": "tight", **kwargs}
    return atomic_output(path, lambda tmp: fig.savefig(tmp, **opts))


def render_rgb(state: Any, params: SceneParams, *, size: int = 400) -> np.ndarray:
    """An ``(size, size, 3)`` uint8 picture of one state (for ``env.render()``)."""
    fig, ax = new_figure((4.0, 4.0), dpi=size // 4)
    setup_axes(ax, params)
    draw_scene(ax, state, params)
    fig.subplots_adjust(0.17, 0.11, 0.98, 0.98)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    return img
