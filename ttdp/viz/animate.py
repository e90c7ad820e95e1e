"""Animation of one pushing episode to GIF (pillow) or MP4 (only when ffmpeg is installed)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ..systems.pusher_slider.params import PusherSliderParams
from .draw import atomic_output, draw_block, draw_pusher, draw_target, new_figure, setup_axes
from .trajectories import as_numpy

__all__ = ["animate_episode", "ffmpeg_available"]

_FACE_NAMES = ("0 left", "1 bottom", "2 right", "3 top")


def ffmpeg_available() -> bool:
    """True if an ``ffmpeg`` executable is on the PATH (needed for MP4)."""
    return shutil.which("ffmpeg") is not None


def animate_episode(
    states: Any,
    params: PusherSliderParams,
    path: str | os.PathLike,
    *,
    every: int | None = None,
    max_frames: int = 150,
    fps: float | None = None,
    trail: bool = True,
    size: tuple[float, float] = (5.0, 5.0),
    dpi: int = 80,
    title: str | None = None,
) -> Path:
    """Write an animation of one episode.

    Args:
        states: ``(T+1, 6)`` states of the episode.
        params: model parameters (geometry, domain, ``dt``).
        path: output file; ``.gif`` (pillow) or ``.mp4`` (needs ffmpeg; raises otherwise).
        every: use every ``every``-th state as a frame; ``None`` picks it so that at most
            ``max_frames`` frames are drawn (the last state is always included).
        max_frames: frame cap used when ``every`` is None.
        fps: frames per second; ``None`` plays in real time (``1 / (every dt)``).
        trail: draw the block-centre path up to the current frame.
        size: figure size in inches.
        dpi: resolution.
        title: title prefix shown above the time stamp.

    Returns:
        The written path (written atomically: temp file, then ``os.replace``).
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    x = as_numpy(states)
    if x.ndim != 2 or x.shape[1] != 6 or x.shape[0] < 1 or not np.all(np.isfinite(x)):
        raise ValueError(f"argument 'states': expected finite (T+1, 6) states, got shape {x.shape}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"argument 'path': expected a .gif or .mp4 file name, got {path.name!r}")
    if suffix == ".mp4" and not ffmpeg_available():
        raise RuntimeError("argument 'path': MP4 needs ffmpeg on the PATH; write a .gif instead")
    t_last = x.shape[0] - 1
    if every is None:
        every = max(1, int(np.ceil(t_last / max(max_frames - 1, 1))))
    if every < 1:
        raise ValueError(f"argument 'every': expected an int >= 1, got {every}")
    frames = sorted(set(range(0, t_last + 1, every)) | {t_last})
    fps = fps if fps is not None else min(50.0, 1.0 / (every * params.dt))

    fig, ax = new_figure(size, dpi)

    def draw(t: int) -> list:
        ax.cla()
        head = f"{title}   " if title else ""
        face = int(round(x[t, 5]))
        setup_axes(ax, params, title=f"{head}t = {t * params.dt:5.2f} s   face {_FACE_NAMES[face]}")
        draw_target(ax, params)
        if trail:
            ax.plot(x[: t + 1, 0], x[: t + 1, 1], color="tab:blue", lw=1.0, alpha=0.7)
        draw_block(ax, x[t], params, color="tab:blue", fill=True)
        draw_pusher(ax, x[t], params)
        return []

    fig.subplots_adjust(0.14, 0.1, 0.97, 0.92)
    anim = FuncAnimation(fig, draw, frames=frames, blit=False, repeat=False)

    def write(tmp: str) -> None:
        if suffix == ".gif":
            anim.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
        else:
            from matplotlib.animation import FFMpegWriter

            anim.save(tmp, writer=FFMpegWriter(fps=fps), dpi=dpi)

    atomic_output(path, write)
    return path
