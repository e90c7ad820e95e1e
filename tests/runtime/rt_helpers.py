"""A synthetic advantage TT on awkward grids (non-uniform nodes, a non-uniform periodic axis,
unsorted discrete values, permuted TT orders) and an independent NumPy reference of the exact
argmax: the dense tensor of the TT, multilinear interpolation written out corner by corner."""

from __future__ import annotations

import itertools
import math

import numpy as np
import torch

from ttdp.dp import Solution, SolverConfig
from ttdp.tt import TT, Axis, Grid

STATE_ORDER = (2, 0, 3, 1)
ACTION_ORDER = (1, 0, 2)
PROJECTION = [
    {"op": "clamp", "lo": -0.8, "hi": 0.9},
    {"op": "wrap", "lo": -math.pi, "period": 2 * math.pi},
    {"op": "none"},
    {"op": "clamp", "lo": 0.1, "hi": 1.7},
]


def grids() -> tuple[Grid, Grid]:
    """Natural-order state and action grids."""
    state = Grid.of(
        Axis.from_nodes([-1.0, -0.7, -0.2, 0.0, 0.5, 1.0], name="x"),
        Axis.from_nodes([-math.pi, -2.0, -0.3, 0.4, 1.1, 2.9], name="th", period=2 * math.pi),
        Axis.discrete([2.0, 0.0, 1.0], name="mode"),
        Axis.from_nodes([0.0, 0.3, 1.0, 2.0], name="z"),
    )
    action = Grid.of(
        Axis.from_nodes([-1.0, -0.2, 0.1, 1.0], name="u"),
        Axis.discrete([3.0, 1.0], name="k"),
        Axis.uniform(0.0, 1.0, 5, name="v"),
    )
    return state, action


def solution(seed: int = 0, ranks: tuple[int, ...] = (4, 5, 3, 6, 4, 3)) -> Solution:
    """A :class:`Solution` whose advantage TT has random cores (TT order)."""
    sg, ag = grids()
    tt_grid = Grid(tuple(sg.axes[i] for i in STATE_ORDER) + tuple(ag.axes[i] for i in ACTION_ORDER))
    g = torch.Generator().manual_seed(seed)
    rk = (1, *ranks, 1)
    cores = [torch.randn(rk[k], n, rk[k + 1], generator=g, dtype=torch.float64)
             for k, n in enumerate(tt_grid.shape)]
    A = TT(cores, tt_grid)
    v_grid = Grid(tt_grid.axes[: sg.d])
    V = TT([torch.randn(1, n, 1, generator=g, dtype=torch.float64) for n in v_grid.shape], v_grid)
    problem = {"name": "synthetic", "state_grid": sg.to_dict(), "action_grid": ag.to_dict(),
               "state_order": list(STATE_ORDER), "action_order": list(ACTION_ORDER)}
    return Solution(V=V, A=A, problem=problem, fingerprint="synthetic", config=SolverConfig())


def project_torch(x: torch.Tensor) -> torch.Tensor:
    """PROJECTION written directly in torch (for :class:`ttdp.dp.Policy`)."""
    th = x[:, 1]
    wrapped = torch.remainder(th + math.pi, 2 * math.pi) - math.pi
    th = torch.where((th >= -math.pi) & (th < math.pi), th, wrapped)
    return torch.stack([x[:, 0].clamp(-0.8, 0.9), th, x[:, 2], x[:, 3].clamp(0.1, 1.7)], 1)


def random_states(n: int, seed: int) -> torch.Tensor:
    """States partly outside the grids (clamped / wrapped), discrete values slightly off."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, 4, generator=g, dtype=torch.float64)
    x = torch.stack([-1.3 + 2.6 * u[:, 0], -9.0 + 18.0 * u[:, 1],
                     torch.floor(3 * u[:, 2]) + 0.2 * (u[:, 3] - 0.5), -0.5 + 3.0 * u[:, 3]], 1)
    return x


def _weights(axis: Axis, x: float) -> list[tuple[int, float]]:
    nodes = np.asarray(axis.nodes)
    if axis.is_discrete:
        return [(int(np.argmin(np.abs(nodes - x))), 1.0)]
    if axis.periodic:
        lo, p = nodes[0], axis.period
        x = lo + math.fmod(math.fmod(x - lo, p) + p, p)
        ext = np.append(nodes, lo + p)
        i = int(np.searchsorted(ext, x, side="right") - 1)
        i = min(i, len(nodes) - 1)
        w = (x - ext[i]) / (ext[i + 1] - ext[i])
        return [(i, 1 - w), ((i + 1) % len(nodes), w)]
    x = min(max(x, nodes[0]), nodes[-1])
    i = min(int(np.searchsorted(nodes, x, side="right") - 1), len(nodes) - 2)
    w = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    return [(i, 1 - w), (i + 1, w)]


def reference_actions(sol: Solution, states: torch.Tensor, project=None) -> np.ndarray:
    """Brute-force argmax over the action grid, in natural order, by dense NumPy arithmetic."""
    cores = [c.numpy() for c in sol.A.cores]
    dense = cores[0]
    for c in cores[1:]:
        dense = np.tensordot(dense, c, axes=([-1], [0]))
    dense = dense[0, ..., 0]  # TT order: state axes, then action axes
    ns = len(sol.state_order)
    sg, ag = sol.state_grid, sol.action_grid
    tt_axes = [sg.axes[i] for i in sol.state_order]
    a_axes = [ag.axes[i] for i in sol.action_order]
    flat = dense.reshape(*dense.shape[:ns], -1)
    combos = list(itertools.product(*[range(a.n) for a in a_axes]))
    x = project(states) if project is not None else states
    out = np.empty((x.shape[0], ag.d))
    for b, row in enumerate(x.tolist()):
        per = [_weights(a, row[i]) for a, i in zip(tt_axes, sol.state_order, strict=True)]
        scores = np.zeros(flat.shape[-1])
        for corner in itertools.product(*per):
            w = math.prod(c[1] for c in corner)
            scores += w * flat[tuple(c[0] for c in corner)]
        best = combos[int(np.argmax(scores))]
        vals = [a_axes[j].nodes[best[j]] for j in range(ag.d)]
        for j, i in enumerate(sol.action_order):
            out[b, i] = vals[j]
    return out
