"""The one-state path of :class:`~ttdp.runtime.PolicyRuntime`: Python scalars and NumPy.

A control loop asks for one action at a time, where torch's per-operator dispatch (a few
microseconds each) would dominate the arithmetic. This path locates the state on each axis with
:func:`bisect.bisect_right` on Python floats (arbitrary sorted nodes, periodic wrap, nearest
discrete choice, as :meth:`ttdp.tt.Axis.locate`), multiplies the row vector by the selected core
slices with NumPy into preallocated buffers, and ends with one ``(r,) @ (r, P)`` product against
the precomputed action-side matrix and an argmax. Not thread-safe (the buffers are shared).
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np
import torch

from ..tt.grid import Axis
from ._prune import Pruner

__all__ = ["AxisLookup", "SinglePath", "factored_wins", "factored_actions"]


class AxisLookup:
    """Scalar neighbour lookup on one axis, same pairs and weights as :meth:`Axis.locate`."""

    __slots__ = ("kind", "nodes", "n", "lo", "hi", "period", "ext")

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

    def locate(self, x: float) -> tuple[int, int, float]:
        """``(i0, i1, w)`` with ``f(x) = (1 - w) f[i0] + w f[i1]`` (``w = 0`` on discrete axes)."""
        nodes = self.nodes
        if self.kind == 2:
            best, bd = 0, abs(x - nodes[0])
            for i in range(1, self.n):
                d = abs(x - nodes[i])
                if d < bd:
                    best, bd = i, d
            return best, best, 0.0
        if self.kind == 1:
            xr = self.lo + (x - self.lo) % self.period
            i = min(max(bisect_right(nodes, xr) - 1, 0), self.n - 1)
            w = (xr - nodes[i]) / (self.ext[i + 1] - nodes[i])
            return i, (i + 1) % self.n, min(max(w, 0.0), 1.0)
        xc = self.lo if x < self.lo else (self.hi if x > self.hi else x)
        i = min(max(bisect_right(nodes, xc) - 1, 0), self.n - 2)
        w = (xc - nodes[i]) / (nodes[i + 1] - nodes[i])
        return i, i + 1, min(max(w, 0.0), 1.0)


class SinglePath:
    """Precomputed NumPy tables for one dtype.

    Args:
        cores: state-side cores in TT order, NumPy ``(r, n, r')`` each.
        lookups: one :class:`AxisLookup` per state TT axis.
        action_matrix: ``(r_s, P)`` contraction of the action cores over the action grid, or
            the factored form ``(first, rest)``: the first action core ``(r_s, n_1, r_1)`` and
            the contraction of the others ``(r_1, P / n_1)``, or a
            :class:`~ttdp.runtime._prune.Pruner`. A full product reads the whole matrix: on
            large action grids (the paper's: 10,000 actions at rank 100, 8 MB in float64)
            that is memory-bound; the factored form reads about half as much on a random TT,
            the pruner (exact too) a few percent on a smooth one.
        action_table: ``(P, m)`` action values (natural order) of each flat action index.
    """

    def __init__(self, cores: list[np.ndarray], lookups: list[AxisLookup],
                 action_matrix: np.ndarray | tuple[np.ndarray, np.ndarray] | Pruner,
                 action_table: np.ndarray) -> None:
        self.lookups = lookups
        self.first = np.ascontiguousarray(cores[0][0])  # (n_1, r_1)
        self.perm, self.pair, self.u, self.lo, self.hi, self.out = [], [], [], [], [], []
        for c in cores[1:]:
            p = np.ascontiguousarray(c.transpose(1, 0, 2))  # (n, r, r')
            rr = p.shape[2]
            self.perm.append(p)
            # slice i beside its partner i + 1 (or 0 on a periodic axis), so one GEMV gives both
            self.pair.append(np.ascontiguousarray(np.concatenate([p, np.roll(p, -1, 0)], 2)))
            u = np.empty(2 * rr, dtype=c.dtype)
            self.u.append(u)
            self.lo.append(u[:rr])
            self.hi.append(u[rr:])
            self.out.append(np.empty(rr, dtype=c.dtype))
        self.v0 = np.empty(self.first.shape[1], dtype=self.first.dtype)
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

    def best(self, x: list[float]) -> int:
        """Flat action index of the argmax for one projected state (TT order, Python floats)."""
        i0, i1, w = self.lookups[0].locate(x[0])
        if w == 0.0:
            v = self.first[i0]
        else:
            v = self.v0
            np.subtract(self.first[i1], self.first[i0], out=v)
            v *= w
            v += self.first[i0]
        for k in range(len(self.perm)):
            i0, i1, w = self.lookups[k + 1].locate(x[k + 1])
            if w == 0.0:
                v = np.dot(v, self.perm[k][i0], out=self.out[k])
                continue
            # the pair table holds i0 and its partner, which is i1 by construction
            np.dot(v, self.pair[k][i0], out=self.u[k])
            v = self.out[k]
            np.subtract(self.hi[k], self.lo[k], out=v)
            v *= w
            v += self.lo[k]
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
