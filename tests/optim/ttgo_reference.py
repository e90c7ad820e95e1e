"""Independent references for the ttdp.optim tests: random TTs on mixed grids and brute force.

Brute force goes through ttdp.tt.eval_points (the library's point evaluation), never through
ttdp.optim, so it checks conditioning and search independently.
"""

from __future__ import annotations

import math

import torch

from ttdp.tt import TT, Axis, Grid, eval_points


def random_axis(n: int, kind: str, g: torch.Generator, name: str = "") -> Axis:
    """``kind``: 'u' uniform, 'p' periodic, 'n' non-uniform, 'd' discrete."""
    if kind == "d":
        vals = torch.randperm(3 * n, generator=g)[:n].double() * 0.5 - 1.0
        return Axis.discrete(vals.tolist(), name=name)
    if kind == "p":
        return Axis.uniform(-math.pi, math.pi, n, periodic=True, name=name)
    if kind == "n":
        gaps = torch.rand(n - 1, generator=g, dtype=torch.float64) + 0.2
        nodes = torch.cat([torch.zeros(1, dtype=torch.float64), gaps.cumsum(0)]) - 0.3
        return Axis.from_nodes(nodes.tolist(), name=name)
    return Axis.uniform(-1.0, 2.0, n, name=name)


def random_tt(
    sizes, kinds, rank: int, g: torch.Generator, *, dtype=torch.float64, nonneg: bool = False
) -> TT:
    """Random TT with i.i.d. normal cores (|.| if ``nonneg``) on a grid of the given axis kinds."""
    pairs = enumerate(zip(sizes, kinds, strict=True))
    grid = Grid.of(*[random_axis(n, k, g, f"a{i}") for i, (n, k) in pairs])
    d = len(sizes)
    ranks = [1] + [rank] * (d - 1) + [1]
    cores = []
    for i in range(d):
        c = torch.randn(ranks[i], sizes[i], ranks[i + 1], generator=g, dtype=torch.float64)
        c = c / math.sqrt(ranks[i])
        cores.append((c.abs() if nonneg else c).to(dtype))
    return TT(cores, grid)


def random_points(grid: Grid, n: int, g: torch.Generator, *, margin: float = 0.0) -> torch.Tensor:
    """``(n, d)`` points: continuous axes uniform in [lo - margin*span, hi + margin*span]
    (between nodes almost surely), discrete axes one of their values."""
    cols = []
    for a in grid.axes:
        if a.is_discrete:
            idx = torch.randint(0, a.n, (n,), generator=g)
            cols.append(torch.tensor(a.nodes, dtype=torch.float64)[idx])
        else:
            span = a.hi - a.lo
            u = torch.rand(n, generator=g, dtype=torch.float64) * (1 + 2 * margin) - margin
            cols.append(a.lo + u * span)
    return torch.stack(cols, dim=1)


def all_indices(sizes) -> torch.Tensor:
    return torch.cartesian_prod(*[torch.arange(n) for n in sizes]).reshape(-1, len(sizes))


def dense(tt: TT) -> torch.Tensor:
    """The full tensor by plain contraction of the cores."""
    out = tt.cores[0][0]
    for c in tt.cores[1:]:
        out = torch.tensordot(out, c, dims=([-1], [0]))
    return out[..., 0]


def brute_force(tt: TT, x: torch.Tensor) -> torch.Tensor:
    """``(N, prod y sizes)`` TT values at every action node for each state.

    The dense tensor interpolated over the cell corners of each state (Grid.locate weights);
    independent of ttdp.optim and of eval_points (``test_reference_matches_eval_points``).
    """
    k = x.shape[1]
    full = dense(tt).reshape(*tt.shape[:k], -1)
    i0, i1, w = tt.grid[:k].locate(x.to(tt.dtype))
    w = w.to(tt.dtype)
    out = torch.zeros(x.shape[0], full.shape[-1], dtype=tt.dtype)
    for corner in range(2**k):
        bits = [(corner >> j) & 1 for j in range(k)]
        idx = tuple(i1[:, j] if b else i0[:, j] for j, b in enumerate(bits))
        weight = torch.ones(x.shape[0], dtype=tt.dtype)
        for j, b in enumerate(bits):
            weight = weight * (w[:, j] if b else 1 - w[:, j])
        out += weight.unsqueeze(1) * full[idx]
    return out


def brute_force_eval_points(tt: TT, x: torch.Tensor) -> torch.Tensor:
    """As :func:`brute_force`, through ``ttdp.tt.eval_points`` (slow; for cross-checks)."""
    k = x.shape[1]
    ygrid = tt.grid[k:]
    yv = ygrid.values(all_indices(ygrid.shape)).to(tt.dtype)
    n, m = x.shape[0], yv.shape[0]
    pts = torch.cat([x.to(tt.dtype).repeat_interleave(m, 0), yv.repeat(n, 1)], dim=1)
    return eval_points(tt, pts).reshape(n, m)
