"""Success maps: where in the domain the evaluation starts of a policy succeed or fail.

One row per policy, three panels: the start positions ``(s_x, s_y)`` coloured by outcome
(success, failure inside the domain, left the domain), the success rate against the start's
``|wrap(s_theta)|``, and against the start's distance to the nearest domain edge.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from .draw import SceneParams, draw_target, save_figure, setup_axes

__all__ = ["OUTCOME_COLOURS", "edge_distance", "binned_rate", "plot_success_maps"]

OUTCOME_COLOURS = {"success": "tab:green", "failed": "tab:orange", "left domain": "tab:red"}
"""Colour of each start outcome in the position panel."""


def _np(x: Any, name: str, ndim: int) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu()
        x = x.double().numpy() if x.dtype != torch.bool else x.numpy()
    a = np.asarray(x)
    if a.ndim != ndim:
        raise ValueError(f"argument '{name}': expected {ndim} dimension(s), got shape {a.shape}")
    return a


def edge_distance(states: Any, params: SceneParams) -> np.ndarray:
    """``(N,)`` distance [m] from each block centre of ``states (N, >=2)`` to the nearest edge
    of the block domain (negative outside)."""
    x = _np(states, "states", 2)
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    sx, sy = x[:, 0], x[:, 1]
    return np.minimum.reduce([sx - x0, x1 - sx, sy - y0, y1 - sy])


def binned_rate(
    values: Any, success: Any, edges: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Success rate per bin: ``values (N,)`` float, ``success (N,)`` bool, ``edges (B+1,)``
    increasing. Returns ``(rate (B,), count (B,))``; ``rate`` is nan in empty bins. A value
    equal to the last edge falls in the last bin; values outside the edges are ignored."""
    v = _np(values, "values", 1).astype(float)
    s = _np(success, "success", 1).astype(bool)
    e = np.asarray(edges, dtype=float)
    if v.shape != s.shape:
        raise ValueError(f"argument 'success': expected shape {v.shape}, got {s.shape}")
    if e.ndim != 1 or e.size < 2 or not np.all(np.diff(e) > 0):
        raise ValueError(f"argument 'edges': expected >= 2 increasing numbers, got {edges!r}")
    idx = np.searchsorted(e, v, side="right") - 1
    idx = np.where(v == e[-1], e.size - 2, idx)
    ok = (idx >= 0) & (idx < e.size - 1)
    count = np.bincount(idx[ok], minlength=e.size - 1).astype(float)
    hits = np.bincount(idx[ok], weights=s[ok].astype(float), minlength=e.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(count > 0, hits / np.maximum(count, 1), np.nan)
    return rate, count.astype(int)


def _bar_panel(ax: Any, values: np.ndarray, success: np.ndarray, edges: np.ndarray,
               xlabel: str, scale: float) -> None:
    rate, count = binned_rate(values, success, edges)
    centres = 0.5 * (edges[1:] + edges[:-1]) * scale
    width = np.diff(edges) * scale * 0.9
    ax.bar(centres, np.nan_to_num(100 * rate), width=width, color="tab:blue", alpha=0.75)
    for c, r, n in zip(centres, rate, count, strict=True):
        if n:
            ax.text(c, min(100 * r, 100) + 1.5, str(n), ha="center", va="bottom", fontsize=6,
                    color="0.3")
    ax.set_ylim(0, 112)
    ax.set_xlim(edges[0] * scale, edges[-1] * scale)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success (%)")
    ax.grid(True, axis="y", alpha=0.3)


def plot_success_maps(
    rows: Sequence[tuple[str, Any, Any, Any]],
    params: SceneParams,
    *,
    bins: int = 8,
    title: str | None = None,
    path: str | os.PathLike | None = None,
    dpi: int = 100,
) -> Any:
    """Success maps of several policies on the same starts.

    Args:
        rows: one ``(label, initial_states (N, 6), success (N,) bool, left_domain (N,) bool)``
            per policy (tensors or arrays; ``N`` may differ between rows).
        params: model parameters (domain bounds).
        bins: number of bins of the ``|s_theta|`` and edge-distance panels.
        title: figure title.
        path: write the figure there (PNG by suffix), atomically.
        dpi: resolution.

    Returns:
        The matplotlib ``Figure`` (Agg canvas; no pyplot state is touched).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    if not rows:
        raise ValueError("argument 'rows': expected at least one (label, states, success, left)")
    if not (isinstance(bins, int) and bins >= 1):
        raise ValueError(f"argument 'bins': expected an int >= 1, got {bins!r}")
    fig = Figure(figsize=(13.0, 4.2 * len(rows)), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(rows), 3, squeeze=False,
                        gridspec_kw={"width_ratios": [1.15, 1.0, 1.0]})
    half = 0.5 * min(np.diff(params.s_x_bounds)[0], np.diff(params.s_y_bounds)[0])
    for (label, states, success, left), (ax_map, ax_th, ax_edge) in zip(rows, axes, strict=True):
        x = _np(states, "states", 2)
        succ = _np(success, "success", 1).astype(bool)
        out = _np(left, "left_domain", 1).astype(bool)
        if not (x.shape[0] == succ.shape[0] == out.shape[0]):
            raise ValueError(
                f"argument 'rows': states, success and left_domain of '{label}' differ in length "
                f"({x.shape[0]}, {succ.shape[0]}, {out.shape[0]})"
            )
        n = x.shape[0]
        kind = {"success": succ, "failed": ~succ & ~out, "left domain": out & ~succ}
        setup_axes(ax_map, params)
        draw_target(ax_map, params)
        for name, mask in kind.items():
            if mask.any():
                ax_map.scatter(x[mask, 0], x[mask, 1], s=6 if name == "success" else 14,
                               c=OUTCOME_COLOURS[name], lw=0, zorder=3 if name != "success" else 2)
        handles = [Line2D([], [], ls="", marker="o", color=OUTCOME_COLOURS[k],
                          label=f"{k} ({int(m.sum())})") for k, m in kind.items()]
        ax_map.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
        ax_map.set_title(f"{label}: {100 * succ.mean():.1f}% of {n} starts", fontsize=10)
        theta = np.abs(np.remainder(x[:, 2] + math.pi, 2 * math.pi) - math.pi)
        _bar_panel(ax_th, theta, succ, np.linspace(0.0, math.pi, bins + 1),
                   "start |s_theta| (deg)", 180.0 / math.pi)
        ax_th.set_title("success vs start angle (bar labels: starts per bin)", fontsize=9)
        dist = edge_distance(x, params)
        _bar_panel(ax_edge, np.clip(dist, 0.0, half), succ, np.linspace(0.0, half, bins + 1),
                   "start distance to the domain edge (cm)", 100.0)
        ax_edge.set_title("success vs distance to the edge", fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
