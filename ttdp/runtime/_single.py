"""The one-state path of :class:`~ttdp.runtime.PolicyRuntime`: Python scalars and NumPy.

A control loop asks for one action at a time, where each library call costs about a
microsecond before any arithmetic (torch's operator dispatch several). So the path is as few
NumPy calls on preallocated buffers as the arithmetic allows, measured in
``benchmarks/bench_policy.py``:

- every axis is located with :func:`bisect.bisect_right` on Python floats (arbitrary sorted
  nodes, periodic wrap, discrete choices: the pairs and weights of :meth:`ttdp.tt.Axis.locate`);
- the leading state axes (two, where the table fits :data:`LEFT_BUDGET`) are read from the
  table of their cores' products over all their node pairs: one gather of the ``2^c`` corner
  rows and one weighted sum replace two core products (on the paper's grid the second one reads
  a 270 kB slice pair);
- each further continuous axis is one GEMV of ``[(1 - w) v, w v]`` against the slice pair
  ``[G_i; G_{i+1}]`` stored one above the other ``(2 r, r')`` (the weights on the ``r`` inputs,
  no lerp pass on the outputs); a discrete axis, or a state on a node, one GEMV with one slice;
- the action side: one ``(r,) @ (r, P)`` product against the precomputed matrix (or its
  factored form), or the exact pruned search of :mod:`ttdp.runtime._prune`, then the argmax.

Products are summed in another order than the TT's own evaluation (the table, the weights on
the inputs): the scores agree to round-off, and so do the argmaxes except between actions
whose scores differ by round-off. Not thread-safe (the buffers are shared).
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np
import torch

from ..tt.grid import Axis, Grid
from ._prune import Pruner
from .projection import Projection

__all__ = ["AxisLookup", "SinglePath", "StateFront", "LEFT_BUDGET", "factored_wins",
           "factored_actions", "finite_floats"]

#: Most elements of the one-state path's leading-axes table (64 MiB in float64; the paper
#: grid's first two axes at rank 135: 5.5 M).
LEFT_BUDGET = 2**23
_MAX_LEFT = 2
# take() into a buffer in mode 'clip' writes directly ('raise' copies through a temporary)
_CLIP = "clip"


class AxisLookup:
    """Scalar neighbour lookup on one axis, same pairs and weights as :meth:`Axis.locate`."""

    __slots__ = ("kind", "nodes", "n", "lo", "hi", "period", "ext", "last")

    def __init__(self, axis: Axis) -> None:
        self.nodes = [float(v) for v in axis.nodes]
        self.n = len(self.nodes)
        if axis.is_discrete:
            self.kind, self.lo, self.hi, self.period = 2, 0.0, 0.0, 0.0
        elif axis.periodic:
            self.kind, self.lo, self.period = 1, self.nodes[0], float(axis.period)
            self.hi = self.lo + self.period
        else:
            self.kind, self.lo, self.hi, self.period = 0, self.nodes[0], self.nodes[-1], 0.0
        self.ext = self.nodes + [self.nodes[0] + self.period]
        # highest left neighbour: the last node on a periodic axis, the one before it otherwise
        self.last = self.n - 1 if self.kind == 1 else max(self.n - 2, 0)

    def locate(self, x: float) -> tuple[int, int, float]:
        """``(i0, i1, w)`` with ``f(x) = (1 - w) f[i0] + w f[i1]`` (``w = 0`` on discrete axes)."""
        nodes = self.nodes
        kind = self.kind
        if kind == 2:
            best, bd = 0, abs(x - nodes[0])
            for i in range(1, self.n):
                d = abs(x - nodes[i])
                if d < bd:
                    best, bd = i, d
            return best, best, 0.0
        if kind == 1:
            x = self.lo + (x - self.lo) % self.period
        elif x <= self.lo:
            x = self.lo
        elif x > self.hi:
            x = self.hi
        i = bisect_right(nodes, x) - 1
        if i < 0:
            i = 0
        elif i > self.last:
            i = self.last
        w = (x - nodes[i]) / (self.ext[i + 1] - nodes[i])
        if w < 0.0:
            w = 0.0
        elif w > 1.0:
            w = 1.0
        return i, (i + 1) % self.n, w


def left_axes(shapes: list[tuple[int, int, int]], budget: int = LEFT_BUDGET) -> int:
    """Leading state axes merged into the one-state table (1 or 2): ``shapes`` the state
    cores' ``(r, n, r')``; two when ``n_1 n_2 r_2 <= budget``."""
    k, size = 1, shapes[0][1]
    while k < min(len(shapes), _MAX_LEFT) and size * shapes[k][1] * shapes[k][2] <= budget:
        size *= shapes[k][1]
        k += 1
    return k


class SinglePath:
    """Precomputed NumPy tables for one dtype.

    Args:
        cores: state-side cores in TT order, float64 NumPy ``(r, n, r')`` each (the tables
            are products of them in float64, then rounded to ``dtype``).
        lookups: one :class:`AxisLookup` per state TT axis.
        action_matrix: ``(r_s, P)`` contraction of the action cores over the action grid, or
            the factored form ``(first, rest)``: the first action core ``(r_s, n_1, r_1)`` and
            the contraction of the others ``(r_1, P / n_1)``, or a
            :class:`~ttdp.runtime._prune.Pruner`. A full product reads the whole matrix: on
            large action grids (the paper's: 10,000 actions at rank 100, 8 MB in float64)
            that is memory-bound; the factored form reads about half as much on a random TT,
            the pruner (exact too) a few percent on a smooth one.
        action_table: ``(P, m)`` action values (natural order) of each flat action index.
        dtype: NumPy dtype of the arithmetic (float64 or float32).
        left_budget: most elements of the leading-axes table (default :data:`LEFT_BUDGET`).
    """

    def __init__(self, cores: list[np.ndarray], lookups: list[AxisLookup],
                 action_matrix: np.ndarray | tuple[np.ndarray, np.ndarray] | Pruner,
                 action_table: np.ndarray, dtype: np.dtype = np.float64,
                 left_budget: int | None = None) -> None:
        dt = np.dtype(dtype)
        self.lookups = lookups
        budget = LEFT_BUDGET if left_budget is None else left_budget
        k = self.n_left = left_axes([c.shape for c in cores], budget)
        left = cores[0][0]  # (n_1, r_1)
        for c in cores[1:k]:
            left = (left @ c.reshape(c.shape[0], -1)).reshape(-1, c.shape[2])
        self.left = np.ascontiguousarray(left.astype(dt))  # (n_1 [n_2], r_k)
        self.left_stride = cores[1].shape[1] if k == 2 else 0
        rk = self.left.shape[1]
        self.c2, self.c4 = np.empty((2, rk), dtype=dt), np.empty((4, rk), dtype=dt)
        self.w2, self.w4 = np.empty(2, dtype=dt), np.empty(4, dtype=dt)
        self.v0 = np.empty(rk, dtype=dt)
        # stages: (lookup, stacked pair (n, 2 r, r') or slices (n, r, r'), u, u_lo, u_hi, out)
        self.stages = []
        for j in range(k, len(cores)):
            c, lk = cores[j], lookups[j]
            p = c.transpose(1, 0, 2)  # (n, r, r')
            r, rr = c.shape[0], c.shape[2]
            if lk.kind != 2:
                nxt = (np.arange(p.shape[0]) + 1) % p.shape[0]
                p = np.concatenate([p, p[nxt]], 1)  # slice i above its partner
            u = np.empty(2 * r, dtype=dt)
            self.stages.append((lk, np.ascontiguousarray(p.astype(dt)), u, u[:r], u[r:],
                                np.empty(rr, dtype=dt), r))
        self.table = np.ascontiguousarray(action_table)
        p = self.table.shape[0]
        self.pruner = action_matrix if isinstance(action_matrix, Pruner) else None
        if self.pruner is not None:
            self.matrix = None
        elif isinstance(action_matrix, tuple):
            first, rest = action_matrix
            n1, r1 = first.shape[1], first.shape[2]
            self.first_action = np.ascontiguousarray(first.reshape(first.shape[0], n1 * r1))
            self.rest = np.ascontiguousarray(rest)
            self.u1 = np.empty(n1 * r1, dtype=first.dtype)
            self.u1m = self.u1.reshape(n1, r1)
            self.scores2 = np.empty((n1, rest.shape[1]), dtype=first.dtype)
            self.scores = self.scores2.reshape(p)
            self.matrix = None
        else:
            self.matrix = np.ascontiguousarray(action_matrix)
            self.scores = np.empty(p, dtype=self.matrix.dtype)

    def vector(self, x: list[float]) -> np.ndarray:
        """The state-side row vector ``(r_s,)`` of one projected state (TT order, Python
        floats); a view of a buffer (or of the table) that the next call overwrites."""
        lk = self.lookups
        i0, i1, w = lk[0].locate(x[0])
        if self.n_left == 2:
            s = self.left_stride
            j0, j1, wj = lk[1].locate(x[1])
            if w == 0.0:
                i1, w = i0, 0.5  # the two rows of axis 1 coincide: weights (1 - wj) / 2, ...
            if wj == 0.0:
                j1, wj = j0, 0.5
            a, b = i0 * s, i1 * s
            c = self.left.take((a + j0, a + j1, b + j0, b + j1), 0, self.c4, _CLIP)
            w4, om, omj = self.w4, 1.0 - w, 1.0 - wj
            w4[0], w4[1], w4[2], w4[3] = om * omj, om * wj, w * omj, w * wj
            v = np.dot(w4, c, out=self.v0)
        elif w == 0.0:
            v = self.left[i0]
        else:
            c = self.left.take((i0, i1), 0, self.c2, _CLIP)
            w2 = self.w2
            w2[0], w2[1] = 1.0 - w, w
            v = np.dot(w2, c, out=self.v0)
        j = self.n_left
        for lk_j, pair, u, lo, hi, out, r in self.stages:
            i0, _, w = lk_j.locate(x[j])
            j += 1
            if w == 0.0:
                v = np.dot(v, pair[i0, :r], out=out)
            else:
                np.multiply(v, 1.0 - w, out=lo)
                np.multiply(v, w, out=hi)
                v = np.dot(u, pair[i0], out=out)
        return v

    def best(self, x: list[float]) -> int:
        """Flat action index of the argmax for one projected state (TT order, Python floats)."""
        v = self.vector(x)
        if self.pruner is not None:
            return self.pruner.best(v)
        if self.matrix is not None:
            np.dot(v, self.matrix, out=self.scores)
        else:
            np.dot(v, self.first_action, out=self.u1)
            np.dot(self.u1m, self.rest, out=self.scores2)
        return int(self.scores.argmax())


def finite_floats(state: object, n: int) -> list[float]:
    """One state as ``n`` Python floats, or ``ValueError`` naming the argument."""
    try:
        vals = [float(v) for v in state]  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"argument 'state': expected {n} numbers, got {state!r}") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"argument 'state': expected {n} finite numbers, got {vals}")
    return vals


class StateFront:
    """One state's way in: discrete values checked, projected (as
    :func:`~ttdp.runtime.projection.project_values`) and put in TT order, in one pass.

    Args:
        grid: the state grid (natural order); projection: the normalized projection;
        order: the TT order of the state axes.
    """

    def __init__(self, grid: Grid, projection: Projection, order: tuple[int, ...]) -> None:
        self.grid = grid
        ops = {"none": 0, "clamp": 1, "wrap": 2}
        self.steps = []
        for k in order:
            ax = grid.axes[k]
            op, a, b = projection[k]
            choices = frozenset(float(v) for v in ax.nodes) if ax.is_discrete else None
            self.steps.append((k, ops[op], a, b, choices))
        self.n = grid.d

    def tt_values(self, vals: list[float]) -> list[float]:
        """Finite natural-order floats (``n``) -> projected values in TT order.

        Raises:
            ValueError: a discrete axis holding a value that is not one of its choices.
        """
        out = []
        for k, op, a, b, choices in self.steps:
            v = vals[k]
            if choices is not None and v not in choices:
                ax = self.grid.axes[k]
                raise ValueError(f"argument 'states': column {k} (axis '{ax.name}') holds "
                                 f"{v!r}, not one of its values {sorted(choices)}")
            if op == 1:
                v = a if v < a else (b if v > b else v)
            elif op == 2 and not a <= v < a + b:
                v = (v - a) % b + a
                if v >= a + b:
                    v -= b
            out.append(v)
        return out

    def from_list(self, vals: list) -> list[float]:
        """:meth:`tt_values` of the ``tolist()`` of a float array, checked: ``n`` finite
        values, else ``ValueError`` naming the argument."""
        if len(vals) != self.n:
            raise ValueError(f"argument 'state': expected {self.n} finite numbers, got {vals}")
        t = sum(vals)
        if t - t != 0.0 and not all(math.isfinite(v) for v in vals):  # inf or NaN in the sum
            raise ValueError(f"argument 'state': expected {self.n} finite numbers, got {vals}")
        return self.tt_values(vals)


def factored_wins(first_shape: tuple[int, ...], n_actions: int, dense_bytes: int) -> bool:
    """Use the factored action side: the float64 ``(r_s, P)`` matrix exceeds ``dense_bytes``
    (about the L2 cache) and the factored form holds fewer elements.

    Args:
        first_shape: ``(r_s, n_1, r_1)`` of the first action core; n_actions: ``P``.
    """
    r_s, n1, r1 = (int(v) for v in first_shape)
    dense = r_s * n_actions
    return dense * 8 > dense_bytes and r_s * n1 * r1 + r1 * (n_actions // n1) < dense


def factored_actions(cores: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Action cores (TT order, at least two) -> (first core ``(r_s, n_1, r_1)``, contraction
    of the others ``(r_1, P / n_1)``), float64."""
    first = cores[0].to(torch.float64)
    x = cores[1].to(torch.float64)
    rest = x.reshape(-1, x.shape[2])
    for c in cores[2:]:
        c = c.to(torch.float64)
        rest = (rest @ c.reshape(c.shape[0], -1)).reshape(-1, c.shape[2])
    return first, rest.reshape(first.shape[2], -1)
