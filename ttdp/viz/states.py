"""States over time: one panel per state coordinate (the figure of any task without its own)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .draw import save_figure
from .trajectories import as_numpy

__all__ = ["plot_states"]


def plot_states(states: Any, names: Sequence[str], dt: float, *, path: str | os.PathLike,
                title: str | None = None) -> Path:
    """Draw ``(T + 1, d)`` states against time ``t = k dt`` [s], one panel per coordinate.

    Args:
        states: ``(T + 1, d)`` tensor or array of finite numbers.
        names: ``d`` coordinate names (panel labels).
        dt: time step [s].
        path: the PNG (written atomically).
        title: figure title.

    Returns:
        The path written.
    """
    x = as_numpy(states)
    if x.ndim != 2 or x.shape[1] != len(names) or not np.all(np.isfinite(x)):
        raise ValueError(f"argument 'states': expected ({'T+1'}, {len(names)}) finite numbers, "
                         f"got shape {x.shape}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d = x.shape[1]
    fig = Figure(figsize=(6.0, 1.6 * d + 0.6), dpi=100)
    FigureCanvasAgg(fig)
    t = np.arange(x.shape[0]) * float(dt)
    axes = fig.subplots(d, 1, sharex=True, squeeze=False)[:, 0]
    for k, ax in enumerate(axes):
        ax.plot(t, x[:, k], color="tab:blue", lw=1.2)
        ax.set_ylabel(names[k] or f"x{k}")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    if title:
        axes[0].set_title(title)
    return save_figure(fig, path)
