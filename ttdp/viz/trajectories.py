"""Trajectory figures of several pushing episodes (like Fig. 2 of the paper).

Each episode gets one colour: its block-centre path, block outlines every few steps (fading in
along the way, the last one solid), the pusher at those steps, and a star where it switched faces.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..systems.pusher_slider.params import PusherSliderParams
from .draw import draw_block, draw_pusher, draw_target, new_figure, save_figure, setup_axes

__all__ = ["as_numpy", "episodes_from_tensor", "plot_trajectories", "plot_rollout"]


def as_numpy(x: Any) -> np.ndarray:
    """``x`` (tensor or array-like) as a float64 numpy array on the CPU."""
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().double().numpy()
    return np.asarray(x, dtype=float)


def episodes_from_tensor(states: Any, lengths: Sequence[int] | None = None) -> list[np.ndarray]:
    """Split a ``(T+1, N, 6)`` trajectory tensor into ``N`` arrays ``(T_i+1, 6)``.

    Args:
        states: ``(T+1, N, 6)`` states.
        lengths: optional number of steps ``T_i`` per episode (e.g. up to a domain exit).
    """
    x = as_numpy(states)
    if x.ndim != 3 or x.shape[2] != 6:
        raise ValueError(f"argument 'states': expected shape (T+1, N, 6), got {x.shape}")
    n = x.shape[1]
    if lengths is not None and len(lengths) != n:
        raise ValueError(f"argument 'lengths': expected {n} entries, got {len(lengths)}")
    return [x[: (int(lengths[i]) + 1 if lengths is not None else None), i] for i in range(n)]


def plot_trajectories(
    episodes: Sequence[Any] | Any,
    params: PusherSliderParams,
    *,
    every: int = 20,
    show_pusher: bool = True,
    colors: Sequence[Any] | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
    ax: Any = None,
    path: str | os.PathLike | None = None,
    size: tuple[float, float] = (7.0, 7.0),
    dpi: int = 110,
) -> Any:
    """Plot block trajectories of several episodes.

    Args:
        episodes: a list of ``(T_i+1, 6)`` state arrays/tensors, or one ``(T+1, N, 6)`` tensor.
        params: model parameters (geometry, domain).
        every: draw a block outline every ``every`` steps (plus the first and the last).
        show_pusher: draw the pusher at the outlined steps.
        colors: one colour per episode (default: the tab10 cycle).
        labels: legend label per episode.
        title: axes title.
        ax: existing axes to draw on (then ``path`` still saves its figure).
        path: save the figure there (atomically); PNG/PDF/SVG by suffix.
        size: figure size in inches (new figure only).
        dpi: resolution (new figure and saving).

    Returns:
        The matplotlib ``Figure``.
    """
    if isinstance(episodes, (torch.Tensor, np.ndarray)) and np.ndim(episodes) == 3:
        episodes = episodes_from_tensor(episodes)
    eps = [as_numpy(e) for e in episodes]
    for i, e in enumerate(eps):
        if e.ndim != 2 or e.shape[1] != 6 or e.shape[0] < 1:
            raise ValueError(
                f"argument 'episodes': entry {i} must have shape (T+1, 6), got {e.shape}"
            )
    if every < 1:
        raise ValueError(f"argument 'every': expected an int >= 1, got {every}")
    if ax is None:
        fig, ax = new_figure(size, dpi)
    else:
        fig = ax.figure
    setup_axes(ax, params, title=title)
    draw_target(ax, params)
    if colors is None:
        from matplotlib import colormaps

        cmap = colormaps["tab10"]
        colors = [cmap(i % 10) for i in range(len(eps))]
    switch_drawn = False
    for i, e in enumerate(eps):
        col = colors[i % len(colors)]
        t_last = e.shape[0] - 1
        ax.plot(
            e[:, 0],
            e[:, 1],
            color=col,
            lw=1.0,
            alpha=0.9,
            zorder=1.5,
            label=labels[i] if labels is not None else None,
        )
        idx = sorted(set(range(0, t_last + 1, every)) | {t_last})
        for t in idx:
            alpha = 0.25 + 0.75 * (t / max(t_last, 1)) ** 2
            final = t == t_last
            draw_block(
                ax,
                e[t],
                params,
                color=col,
                alpha=1.0 if final else alpha,
                lw=1.6 if final else 0.9,
                fill=final,
            )
            if show_pusher:
                draw_pusher(
                    ax,
                    e[t],
                    params,
                    color=col,
                    alpha=1.0 if final else alpha,
                    ms=5.0 if final else 3.5,
                )
        ax.plot(e[0, 0], e[0, 1], marker="o", color=col, ms=4, zorder=2.5)
        faces = np.round(e[:, 5])
        sw = np.nonzero(faces[1:] != faces[:-1])[0] + 1
        if sw.size:
            ax.plot(
                e[sw, 0],
                e[sw, 1],
                ls="none",
                marker="*",
                ms=11,
                mfc=col,
                mec="black",
                mew=0.7,
                zorder=4,
                label=None if switch_drawn else "face switch",
            )
            switch_drawn = True
            for t in sw:
                draw_block(ax, e[t], params, color=col, alpha=0.9, lw=1.1, marker=True)
                draw_pusher(ax, e[t], params, color=col, alpha=0.9, ms=4.0)
    if labels is not None or switch_drawn:
        # below the axes, so that it never hides a trajectory
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.09), fontsize=8, ncol=2, framealpha=0.9
        )
    if path is not None:
        save_figure(fig, Path(path), dpi=dpi)
    return fig


def plot_rollout(
    result: Any, params: PusherSliderParams, *, max_episodes: int = 10, **kwargs: Any
) -> Any:
    """Plot the first ``max_episodes`` episodes of a recorded
    :class:`~ttdp.sim.rollout.RolloutResult`, each cut at its domain exit."""
    if result.states is None:
        raise ValueError("argument 'result': the rollout was run with record=False")
    n = min(int(max_episodes), result.states.shape[1])
    ex = result.exit_step[:n].tolist()
    lengths = [e if e >= 0 else result.n_steps for e in ex]
    eps = episodes_from_tensor(result.states[:, :n], lengths)
    return plot_trajectories(eps, params, **kwargs)
