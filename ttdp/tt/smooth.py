"""Node-level smoothing of a TT along chosen axes (a low-pass filter applied to the cores).

A TT-Cross result can carry an error that alternates from node to node along a fine axis.
When the function is then evaluated at points shifted by a fraction of a few nodes (a value
function looked up after one step of dynamics), that jagged error no longer cancels in
differences such as ``V(f(s, a)) - V(s)`` and it becomes part of the next function to
approximate, which needs more rank to follow it. :func:`smooth` removes it: along each chosen
axis the cores are multiplied by the three-point binomial filter ``[1, 2, 1] / 4`` (wrapped on
a periodic axis; the two end nodes of a bounded axis are kept as they are). On uniform nodes
the filter keeps constants and linear functions exactly, removes the node-alternating mode
completely and damps a sinusoid of wavelength ``L`` nodes by ``cos^2(pi / L)`` (10 nodes: 0.90,
20 nodes: 0.98). It acts on one core per axis, so the ranks do not change.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from .tensor import TT, check_tt

__all__ = ["binomial_filter", "smooth"]


def binomial_filter(
    n: int,
    *,
    periodic: bool = False,
    passes: int = 1,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> torch.Tensor:
    """The ``(n, n)`` matrix of ``passes`` applications of the ``[1, 2, 1] / 4`` filter.

    Args:
        n: nodes on the axis (>= 3).
        periodic: wrap around (the node after the last is the first); otherwise rows 0 and
            ``n - 1`` are those of the identity.
        passes: applications (>= 1); ``p`` passes are the ``2p + 1``-point binomial filter.
        dtype, device: of the result.

    Returns:
        ``(n, n)`` float tensor ``F``; ``F @ x`` smooths a vector ``x`` of node values. Every
        row sums to 1.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 3:
        raise ValueError(f"argument 'n': expected an int >= 3, got {n!r}")
    if isinstance(passes, bool) or not isinstance(passes, int) or passes < 1:
        raise ValueError(f"argument 'passes': expected an int >= 1, got {passes!r}")
    i = torch.arange(n, device=device)
    k = torch.zeros(n, n, dtype=dtype, device=device)
    k[i, i] = 0.5
    if periodic:
        k[i, (i - 1) % n] += 0.25
        k[i, (i + 1) % n] += 0.25
    else:
        inner = i[1:-1]
        k[inner, inner - 1] = 0.25
        k[inner, inner + 1] = 0.25
        k[0, 0] = k[n - 1, n - 1] = 1.0
    out = k
    for _ in range(passes - 1):
        out = k @ out
    return out


def smooth(tt: TT, axes: Sequence[int] | Mapping[int, int], *, passes: int = 1) -> TT:
    """``tt`` filtered along ``axes`` by :func:`binomial_filter` (ranks unchanged).

    Args:
        tt: a TT with a grid (the grid says which axes are periodic or discrete).
        axes: indices of continuous axes of ``tt.grid`` with at least 3 nodes, each at most
            once; or a mapping ``{axis: passes}`` for a number of passes per axis.
        passes: filter applications per axis (>= 1) when ``axes`` is a sequence.

    Returns:
        A new TT on the same grid, same dtype and device; equal to applying the filter matrix
        along each of ``axes`` to the dense tensor.

    Raises:
        ValueError: no grid, an axis index out of range, repeated, discrete or with < 3 nodes.
    """
    tt = check_tt("tt", tt)
    if tt.grid is None:
        raise ValueError("argument 'tt': expected a TT with a grid (smooth needs its axes)")
    per_axis = dict(axes) if isinstance(axes, Mapping) else None
    axes = list(per_axis) if per_axis is not None else list(axes)
    if len(set(axes)) != len(axes):
        raise ValueError(f"argument 'axes': expected distinct axis indices, got {axes}")
    cores = list(tt.cores)
    for k in axes:
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < tt.d:
            raise ValueError(f"argument 'axes': expected indices in [0, {tt.d}), got {k!r}")
        ax = tt.grid[k]
        if ax.is_discrete:
            raise ValueError(
                f"argument 'axes': axis {k} ('{ax.name}') is discrete; only continuous axes "
                "can be smoothed"
            )
        n = cores[k].shape[1]
        if n < 3:
            raise ValueError(f"argument 'axes': axis {k} ('{ax.name}') has {n} < 3 nodes")
        p = per_axis[k] if per_axis is not None else passes
        f = binomial_filter(n, periodic=ax.periodic, passes=p, dtype=cores[k].dtype,
                            device=cores[k].device)
        cores[k] = torch.einsum("mn,anb->amb", f, cores[k])
    return TT(cores, grid=tt.grid)
