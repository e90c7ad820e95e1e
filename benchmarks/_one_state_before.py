"""The previous one-state path of ``PolicyRuntime`` (before the leading-axes table, the inputs'
weights, the float32 bounds and screen; ``ttdp/runtime/_single.py`` and ``_prune.py`` as of
commit 87eff66), kept for ``bench_policy.py``'s before / now table, measured in the same run.
Benchmark code only: the library does not import it."""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from ttdp.runtime._single import finite_floats
from ttdp.runtime.projection import project_values
from ttdp.tt.grid import Axis

__all__ = ["AxisLookup", "SinglePath", "PruneTables", "Pruner", "before_path", "before_act"]

_SLACK = 1e-12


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


class PruneTables:
    """The float64 bound tables of one basis rank (independent of the call's dtype).

    Args:
        matrix: ``(r, P)`` float64 action-side matrix.
        basis: ``(r, k)`` float64 orthonormal columns.
        ids: ``(G, b)`` flat action indices of the blocks (:func:`block_ids`).
    """

    def __init__(self, matrix: np.ndarray, basis: np.ndarray, ids: np.ndarray) -> None:
        r, _ = matrix.shape
        k = basis.shape[1]
        w = basis.T @ matrix  # (k, P)
        res = matrix - basis @ w
        norms = np.sqrt(np.einsum("ij,ij->j", matrix, matrix))
        e = np.sqrt(np.einsum("ij,ij->j", res, res)) * (1 + _SLACK) + _SLACK * norms
        # the residual's part along the basis (zero up to U's rounding) enters the margin
        along = basis.T @ res
        self.gmax = float(np.sqrt(np.einsum("ij,ij->j", along, along)).max())
        wb = w[:, ids]  # (k, G, b)
        c = 0.5 * (wb.min(2) + wb.max(2))
        h = np.abs(wb - c[:, :, None]).max(2) * (1 + _SLACK)
        emax = e[ids].max(1)
        # one GEMV per stage: [c | emax | h] @ [z, rho, |z|] and [W_a | e_a] @ [z, rho]
        self.bounds = np.ascontiguousarray(np.concatenate([c.T, emax[:, None], h.T], 1))
        self.rows = np.ascontiguousarray(np.concatenate([w.T, e[:, None]], 1)[ids])
        self.basis_t = np.ascontiguousarray(basis.T)
        self.basis = np.ascontiguousarray(basis)
        self.ids = ids
        self.k, self.r = k, r
        self.mmax = float(norms.max())
        self.scale = float(max(self.mmax, np.abs(self.bounds).sum(1).max(),
                               np.abs(self.rows).sum(2).max()))


class Pruner:
    """The pruned argmax for one dtype.

    Args:
        tables: :class:`PruneTables` (float64 bounds).
        mrows: :func:`block_rows` of the action-side matrix in the call's dtype (float32 or
            float64).
    """

    def __init__(self, tables: PruneTables, mrows: np.ndarray) -> None:
        t = self.t = tables
        g, b = t.ids.shape
        if mrows.shape != (g * b, t.r):
            raise ValueError(f"argument 'mrows': expected shape {(g * b, t.r)}, got "
                             f"{mrows.shape}")
        self.block = b
        self.mrows = mrows
        self.mblocks = mrows.reshape(g, b, t.r)
        self.flat_ids = t.ids.ravel()
        self.row_of = np.arange(g * b).reshape(g, b)
        k = t.k
        self.zz = np.empty(2 * k + 1)  # [z, rho, |z|]
        self.res = np.empty(t.r)
        self.ub = np.empty(g)
        # margin per unit ||v||: rounding of L (r-term sum in the call's dtype, and M's own
        # rounding to it) plus that of the float64 bounds and U's orthogonality
        eps = float(np.finfo(mrows.dtype).eps)
        self.tol_per_norm = ((t.r + 2) * eps * t.mmax + 1e-10 * t.scale + 2 * t.gmax)
        self.last = (0, 0)  # (blocks kept, candidates scored) of the latest call

    def best(self, v: np.ndarray) -> int:
        """Flat action index of ``argmax_a v . M[:, a]`` (first one on ties).

        Args:
            v: ``(r,)`` state vector in the pruner's dtype.
        """
        t, k, zz = self.t, self.t.k, self.zz
        v64 = v if v.dtype == np.float64 else v.astype(np.float64)
        z = np.dot(t.basis_t, v64, out=zz[:k])
        res = self.res
        np.dot(t.basis, z, out=res)
        np.subtract(v64, res, out=res)
        zz[k] = math.sqrt(float(np.dot(res, res))) * (1 + _SLACK)
        np.abs(z, out=zz[k + 1 :])
        tol = self.tol_per_norm * math.sqrt(float(np.dot(v64, v64)))
        ub = np.dot(t.bounds, zz, out=self.ub)
        g0 = int(ub.argmax())
        s0 = np.dot(self.mblocks[g0], v)
        lo = float(s0.max()) - tol
        sel = np.flatnonzero(ub >= lo)
        if len(sel) == 1:  # the first block holds every candidate
            self.last = (1, self.block)
            return self._pick(self.row_of[g0], s0, v, tol)
        ua = np.dot(t.rows[sel].reshape(-1, k + 1), zz[: k + 1])
        keep = np.flatnonzero(ua >= lo)
        rows = self.row_of[sel].ravel()[keep]
        self.last = (len(sel), len(rows))
        return self._pick(rows, np.dot(self.mrows[rows], v), v, tol)

    def _pick(self, rows: np.ndarray, s: np.ndarray, v: np.ndarray, tol: float) -> int:
        """The first action of the best score among ``rows`` (scores ``s``). A GEMV may sum
        rows in different orders (unrolled and remainder loops), so the scores within its
        round-off of the best are summed again row by row, in one order for all: identical
        columns then tie exactly, and the first one wins."""
        near = np.flatnonzero(s >= float(s.max()) - tol)
        if len(near) == 1:
            return int(self.flat_ids[rows[near[0]]])
        rows = rows[near]
        s = (self.mrows[rows] * v).sum(1)
        return int(self.flat_ids[rows[s == s.max()]].min())


def before_path(rt, dtype) -> SinglePath:
    """The previous one-state path of runtime ``rt`` in ``dtype`` (torch), with the same
    search as ``rt`` now (full product, factored, or pruned at the same basis rank)."""
    import torch

    npd = np.float32 if dtype == torch.float32 else np.float64
    cores = [c.numpy().astype(npd) for c in rt.cores[: rt.n_state]]
    lookups = [AxisLookup(a) for a in rt.state_grid_tt.axes]
    pr = rt._search(dtype)[0]
    if pr is not None:
        m = rt.action_matrix.numpy()
        basis = np.ascontiguousarray(pr.t.basis_t.T)
        tabs = PruneTables(m, basis, pr.t.ids)
        mat = Pruner(tabs, np.ascontiguousarray(m.T[pr.t.ids.ravel()].astype(npd)))
    else:
        mat = rt._single_matrix()
        mat = (tuple(x.numpy().astype(npd) for x in mat) if isinstance(mat, tuple)
               else mat.numpy().astype(npd))
    return SinglePath(cores, lookups, mat, rt.action_table.numpy().astype(npd))


def before_act(rt, sp: SinglePath, state) -> np.ndarray:
    """The previous ``PolicyRuntime.act`` on one NumPy state (its validation, projection and
    reordering, then :class:`SinglePath`)."""
    arr = np.asarray(state)
    if arr.dtype != np.float32:
        arr = arr.astype(np.float64)
    vals = finite_floats(arr.tolist(), rt.n_state)
    for k in rt._discrete:
        if vals[k] not in rt._front.steps[rt.state_order.index(k)][4]:
            raise ValueError(f"column {k}: not a choice")
    x = project_values(rt.projection, vals)
    p = sp.best([x[i] for i in rt.state_order])
    return sp.table[p].copy()
