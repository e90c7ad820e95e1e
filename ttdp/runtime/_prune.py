"""Exact pruned enumeration: the one-state argmax of ``v @ M`` without reading all of ``M``.

The one-state path ends with ``argmax_a v . M[:, a]`` over the ``P`` columns of the ``(r, P)``
action-side matrix. On the paper's grid (10,000 actions, rank 100-200) reading ``M`` is most of
the call, and it is memory-bound. An advantage TT of a real task is smooth in the actions: ``M``
is close to a low-rank matrix and neighbouring columns are close. So, once per policy:

- a rank-``k`` orthonormal basis ``U`` ``(r, k)`` (top eigenvectors of ``M M^T``), the
  coordinates ``W = U^T M`` ``(k, P)`` and each column's residual norm
  ``e_a = ||M_a - U W_a||``;
- the actions in blocks of neighbouring nodes (tiles of :data:`TILE` nodes along each
  continuous action axis, one node along discrete ones: 25 actions on the pusher's grid); per
  block ``g`` the midpoint ``c_g`` and the half-range ``h_g`` of ``W`` over its actions, and the
  largest residual norm.

A call with state vector ``v``: ``z = U^T v``, ``rho = ||v - U z||`` (bounded from
``||v||^2 - ||z||^2`` with a slack for its rounding). As
``v . M_a = z . W_a + (v - U z) . (M_a - U W_a)`` (up to the rounding of ``U``'s orthogonality,
``gmax`` below),

    v . M_a <= z . c_g + |z| . h_g + rho * max_{a in g} e_a      for every action a of block g,
    v . M_a <= z . W_a + rho * e_a.

The exact scores of the block with the highest bound give a lower bound ``L`` of the maximum;
the blocks whose bound is below ``L`` are dropped, then the actions of the other blocks whose
own bound is below ``L``; the remaining candidates are scored exactly (rows of ``M`` in the
call's dtype; in float64 screened in float32 first, then only those within the float32 error
bound of the best re-scored in float64). ``z`` and ``rho`` are float64, the two bound GEMVs
float32 (half the bytes), and every comparison has a margin that covers the rounding of ``L``
(an ``r``-term dot product), of the float32 tables, sums and thresholds, so every action that
can be the maximum stays a candidate: the answer is the argmax over the whole grid
(the first maximal action on ties, as :func:`numpy.argmax`; actions whose scores differ only
by round-off may be resolved differently, as with any other summation order).

How much is pruned depends on the TT (it is exact either way, and no slower than about a full
pass on a TT that is not smooth): :func:`calibrate` counts the blocks and candidates on seeded
sample states and :func:`ttdp.runtime.cost.predict_pruned` turns them into seconds, against
which the runtime weighs the full product.

:meth:`Pruner.best_many` runs the same search for a batch of states (the CPU batch path): the
block bounds of all states in one GEMM, then gathers of the kept pairs and candidates and a
segmented argmax. A gathered element costs tens of times a GEMM's multiply-add, so it pays
only where very few blocks survive (:func:`decide_batch_search`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from ..tt.grid import Grid
from .cost import (
    PRUNE_WIN,
    batch_max_kept,
    batch_prune_wins,
    predict_full_action,
    predict_pruned,
)

__all__ = ["TILE", "RANKS", "PRUNE_MIN", "decide_search", "decide_batch_search", "block_ids",
           "block_rows", "PruneTables", "Pruner", "eigenbasis", "calibrate", "sample_vectors"]

#: Nodes per block along each continuous action axis.
TILE = 5
#: Basis ranks ``k`` tried by :func:`calibrate` (those below the rank ``r``).
RANKS = (8, 16, 24, 32)
#: Fewest elements of the action-side matrix for which ``search="auto"`` considers pruning
#: (below, the full product is in cache and takes a few microseconds).
PRUNE_MIN = 2**17
#: Most gathered bound elements of one :meth:`Pruner.best_many` pass (32 MiB in float32):
#: a larger batch is split in halves.
PAIR_BUDGET = 2**23
#: Seeded sample states of the cost model.
N_SAMPLES = 64
# take() with out= and its default mode 'raise' copies through a buffer: 'clip' writes
# directly, about 2x faster (the indices are in range by construction)
_CLIP = "clip"
# relative slack on norms computed in float64 (their own rounding is ~1e-15)
_SLACK = 1e-12


def block_ids(sizes: Sequence[int], discrete: Sequence[bool], tile: int = TILE) -> np.ndarray:
    """Flat action indices (raveled in C order over ``sizes``, as the action-side matrix's
    columns) of each block: ``(G, b)`` int64. A block spans ``tile`` consecutive nodes of each
    continuous axis (``min(tile, n)``) and one node of each discrete one; blocks at the upper
    end of an axis repeat its last node (a repeated action changes no argmax)."""
    sizes = [int(n) for n in sizes]
    tiles = [1 if d else min(tile, n) for n, d in zip(sizes, discrete, strict=True)]
    strides = np.cumprod([1] + sizes[::-1])[:-1][::-1]
    m = len(sizes)
    flat = np.zeros([1] * (2 * m), dtype=np.int64)
    for j, (n, t) in enumerate(zip(sizes, tiles, strict=True)):
        starts = np.arange(0, n, t)
        node = np.minimum(starts[:, None] + np.arange(t)[None], n - 1) * strides[j]
        shape = [1] * (2 * m)
        shape[j], shape[m + j] = len(starts), t
        flat = flat + node.reshape(shape)
    return np.ascontiguousarray(flat.reshape(-1, math.prod(tiles)))


def eigenbasis(matrix: np.ndarray) -> np.ndarray:
    """Orthonormal eigenvectors of ``M M^T`` by decreasing eigenvalue: ``(r, r)`` float64 for
    ``matrix (r, P)`` float64 (the left singular vectors of ``M``; only their orthonormality
    matters for exactness, not their accuracy)."""
    _, vecs = np.linalg.eigh(matrix @ matrix.T)
    return np.ascontiguousarray(vecs[:, ::-1])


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
        self.ids = ids
        self.k, self.r = k, r
        self.mmax = float(norms.max())
        # rho^2 <= ||v||^2 - ||z||^2 + rho_slack ||v||^2 in float64 (the rounding of z = U^T v,
        # of both squared norms and of U^T U - I; see Pruner.best)
        ugap = float(np.linalg.norm(basis.T @ basis - np.eye(k), 2))
        self.rho_slack = (2 * r * math.sqrt(k) + 2 * r + k + 8) * 2.0**-52 + 2 * ugap
        self.scale = float(max(self.mmax, np.abs(self.bounds).sum(1).max(),
                               np.abs(self.rows).sum(2).max()))
        # the bound GEMVs run in float32 (half the bytes); Pruner.best widens the comparisons
        # by their rounding, bounded with these row sums
        self.bounds32 = self.bounds.astype(np.float32)
        self.rows32 = self.rows.astype(np.float32)
        self.scale_b = float(np.abs(self.bounds).sum(1).max())
        self.scale_r = float(np.abs(self.rows).sum(2).max())


class Pruner:
    """The pruned argmax for one dtype.

    The bound GEMVs run in float32 whatever the call's dtype, their comparisons widened by
    their rounding error (``slack_b``, ``slack_r`` per unit ``||v||``). In float64 the exact
    scores are screened in float32 too: every candidate's float32 score is within ``delta``
    of its float64 one, so the float64 maximum is among those within ``2 delta`` of the float32
    maximum (usually one), which alone are scored in float64 (half the bytes of scoring every
    candidate in float64; the batch path's screen, :meth:`ttdp.runtime._cpu.CpuPlan._screen`).

    Args:
        tables: :class:`PruneTables` (float64 bounds and their float32 copies).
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
        self.screen = mrows.dtype == np.float64
        self.m32 = mrows.astype(np.float32) if self.screen else mrows
        self.mblocks32 = self.m32.reshape(g, b, t.r)
        self.flat_ids = t.ids.ravel()
        self.row_of = np.arange(g * b).reshape(g, b)
        k = t.k
        self.zz = np.empty(2 * k + 1)  # [z, rho, |z|]
        self.z, self.za = self.zz[:k], self.zz[k + 1 :]
        self.zz32 = np.empty(2 * k + 1, dtype=np.float32)
        self.zr32 = self.zz32[: k + 1]
        self.v32 = np.empty(t.r, dtype=np.float32)
        self.ub = np.empty(g, dtype=np.float32)
        self.s0 = np.empty(b, dtype=np.float32)
        self._blocks(min(g, 64))
        self._cands(min(g * b, 1024))
        # margin per unit ||v||: rounding of L (r-term sum in the call's dtype, and M's own
        # rounding to it) plus that of the float64 bounds and U's orthogonality
        eps = float(np.finfo(mrows.dtype).eps)
        self.tol_per_norm = ((t.r + 2) * eps * t.mmax + 1e-10 * t.scale + 2 * t.gmax)
        self.rho_slack = t.rho_slack
        u32 = 2.0**-24  # float32 unit round-off
        # |float32 score - exact score| <= delta ||v||: the rounding of v and M to float32 and
        # of an r-term sum (Cauchy-Schwarz on |v| . |M_a|)
        self.delta_per_norm = (t.r + 4) * u32 * t.mmax * 1.01 if self.screen else 0.0
        # float32 bound GEMVs: the rounding of the tables, of [z, rho, |z|] (entries <= ||v||),
        # of the sums and of the threshold to float32 (|lo| <= scale ||v||)
        self.slack_b = (2 * k + 8) * u32 * t.scale_b * 1.01
        self.slack_r = (k + 7) * u32 * t.scale_r * 1.01
        self.last = (0, 0)  # (blocks kept, candidates scored) of the latest call

    def _blocks(self, n: int) -> None:
        """Gather buffers for ``n`` kept blocks (grown on demand, never per call)."""
        b, k = self.block, self.t.k
        self.rbuf = np.empty((n, b, k + 1), dtype=np.float32)
        self.uabuf = np.empty(n * b, dtype=np.float32)

    def _cands(self, n: int) -> None:
        """Gather buffers for ``n`` candidates."""
        self.cbuf = np.empty((n, self.t.r), dtype=np.float32)
        self.sbuf = np.empty(n, dtype=np.float32)

    def best(self, v: np.ndarray) -> int:
        """Flat action index of ``argmax_a v . M[:, a]`` (first one on ties).

        Args:
            v: ``(r,)`` state vector in the pruner's dtype.
        """
        t, k, b = self.t, self.t.k, self.block
        if self.screen:
            v64, v32 = v, self.v32
            np.copyto(v32, v, casting="same_kind")
        else:
            v64, v32 = v.astype(np.float64), v
        z = np.dot(t.basis_t, v64, out=self.z)
        nv2 = float(np.dot(v64, v64))
        # rho = ||v - U z|| from ||v||^2 - ||z||^2, whose rounding (and U's orthogonality)
        # rho_slack covers: one GEMV fewer than forming the residual
        rho2 = nv2 - float(np.dot(z, z)) + self.rho_slack * nv2
        self.zz[k] = math.sqrt(rho2) * (1 + _SLACK) if rho2 > 0.0 else 0.0
        np.abs(z, out=self.za)
        np.copyto(self.zz32, self.zz, casting="same_kind")
        nv = math.sqrt(nv2)
        tol, delta = self.tol_per_norm * nv, self.delta_per_norm * nv
        ub = np.dot(t.bounds32, self.zz32, out=self.ub)
        g0 = int(ub.argmax())
        s0 = np.dot(self.mblocks32[g0], v32, out=self.s0)
        lo = float(s0.max()) - tol - delta  # at most the best score less tol
        sel = np.flatnonzero(ub >= lo - self.slack_b * nv)
        ns = len(sel)
        if ns == 1:  # the first block holds every candidate
            self.last = (1, b)
            return self._final(self.row_of[g0], s0, v, tol, delta)
        if ns > self.rbuf.shape[0]:
            self._blocks(max(ns, 2 * self.rbuf.shape[0]))
        rb = t.rows32.take(sel, 0, self.rbuf[:ns], _CLIP)
        ua = np.dot(rb.reshape(ns * b, k + 1), self.zr32, out=self.uabuf[: ns * b])
        keep = np.flatnonzero(ua >= lo - self.slack_r * nv)
        rows = self.row_of.take(sel, 0).ravel().take(keep)
        nr = len(rows)
        self.last = (ns, nr)
        if nr > self.cbuf.shape[0]:
            self._cands(max(nr, 2 * self.cbuf.shape[0]))
        cand = self.m32.take(rows, 0, self.cbuf[:nr], _CLIP)
        return self._final(rows, np.dot(cand, v32, out=self.sbuf[:nr]), v, tol, delta)

    def _final(self, rows: np.ndarray, s: np.ndarray, v: np.ndarray, tol: float,
               delta: float) -> int:
        """The argmax among candidate ``rows`` from their float32 scores ``s``: in float32
        directly, in float64 from the float64 scores of those within ``2 delta`` of the best
        (the float64 maximum is one of them)."""
        if not self.screen:
            return self._pick(rows, s, v, tol)
        i = int(s.argmax())
        top = float(s[i])
        # less one float32 ulp of top: the comparison rounds the threshold to float32
        near = np.flatnonzero(s >= top - 2.0 * delta - abs(top) * 2.0**-22)
        if len(near) == 1:
            return int(self.flat_ids[rows[i]])
        rows = rows.take(near)
        return self._pick(rows, np.dot(self.mrows.take(rows, 0), v), v, tol)

    def _pick(self, rows: np.ndarray, s: np.ndarray, v: np.ndarray, tol: float) -> int:
        """The first action of the best score among ``rows`` (scores ``s`` in ``v``'s dtype).
        A GEMV may sum rows in different orders (unrolled and remainder loops), so the scores
        within its round-off of the best are summed again row by row, in one order for all:
        identical columns then tie exactly, and the first one wins."""
        i = int(s.argmax())
        near = s >= float(s[i]) - tol
        if np.count_nonzero(near) == 1:
            return int(self.flat_ids[rows[i]])
        rows = rows[near]
        s = (self.mrows[rows] * v).sum(1)
        return int(self.flat_ids[rows[s == s.max()]].min())


    # ----- many states at once (the CPU batch path) ----------------------------------------
    def best_many(self, v: np.ndarray, max_kept: int | None = None) -> np.ndarray:
        """:meth:`best` for each row of ``v`` ``(B, r)`` (the pruner's dtype): ``(B,)`` flat
        action indices (intp).

        The same bounds and margins as :meth:`best`, as GEMMs and gathers over the batch: the
        block bounds of every state in one GEMM, the lower bound from each state's top block,
        the per-action bounds of the (state, block) pairs kept, then the exact scores of the
        candidates and a segmented argmax (per state, the same tie rules as :meth:`best`). Its
        temporaries grow with ``B`` times the kept blocks: callers pass chunks
        (:meth:`chunk_rows`). A state that keeps more than ``max_kept`` blocks (where the
        advantage is nearly flat over the actions, e.g. at the goal) gets ``-1``: the caller
        scores it with the full product, cheaper there.
        """
        t, k = self.t, self.t.k
        if v.ndim != 2 or v.shape[1] != t.r or v.dtype != self.mrows.dtype:
            raise ValueError(f"argument 'v': expected a (B, {t.r}) {self.mrows.dtype} "
                             f"array, got {v.shape} {v.dtype}")
        n = v.shape[0]
        if self.screen:
            v64, v32 = v, v.astype(np.float32)
        else:
            v64, v32 = v.astype(np.float64), v
        z = v64 @ t.basis_t.T  # (B, k)
        nv2 = np.einsum("ij,ij->i", v64, v64)
        rho2 = nv2 - np.einsum("ij,ij->i", z, z) + self.rho_slack * nv2
        zz = np.empty((n, 2 * k + 1), dtype=np.float32)  # [z, rho, |z|] per state
        zz[:, :k] = z
        zz[:, k] = np.sqrt(np.maximum(rho2, 0.0)) * (1 + _SLACK)
        np.abs(z, out=z)
        zz[:, k + 1 :] = z
        nv = np.sqrt(nv2)
        ub = zz @ t.bounds32.T  # (B, G) block bounds
        # the lower bound, as best(): the best exact score of the state's top block (one
        # action of it instead keeps about twice the blocks on the paper's grid)
        s0 = np.matmul(self.mblocks32[ub.argmax(1)], v32[:, :, None])[:, :, 0]
        lo = s0.max(1).astype(np.float64) - (self.tol_per_norm + self.delta_per_norm) * nv
        keep = ub >= _down32(lo - self.slack_b * nv)[:, None]
        out = np.full(n, -1, dtype=np.intp)
        rows = np.arange(n)
        if max_kept is not None:
            rows = np.flatnonzero(np.count_nonzero(keep, axis=1) <= max_kept)
        if rows.size:
            out[rows] = self._candidates(v64[rows], v32[rows], zz[rows], nv[rows], lo[rows],
                                         keep[rows])
        return out

    def _candidates(self, v64: np.ndarray, v32: np.ndarray, zz: np.ndarray, nv: np.ndarray,
                    lo: np.ndarray, keep: np.ndarray) -> np.ndarray:
        """:meth:`best_many` from the block bounds on: per-action bounds of the kept (state,
        block) pairs, the candidates' exact scores, the segmented argmax. Per-state arrays
        (``keep``: ``(B, G)`` kept blocks); halves of the batch while the pairs' gathered
        elements exceed :data:`PAIR_BUDGET` (memory bounded)."""
        t, k, b = self.t, self.t.k, self.block
        n = v64.shape[0]
        # (1-D nonzero, then divmod: ~8x faster than the 2-D nonzero on a sparse mask)
        si, gi = np.divmod(np.flatnonzero(keep), keep.shape[1])  # sorted by state
        if si.shape[0] * b * (k + 1) > PAIR_BUDGET and n > 1:
            h = n // 2
            return np.concatenate([self._candidates(v64[:h], v32[:h], zz[:h], nv[:h], lo[:h],
                                                    keep[:h]),
                                   self._candidates(v64[h:], v32[h:], zz[h:], nv[h:], lo[h:],
                                                    keep[h:])])
        tol, delta = self.tol_per_norm * nv, self.delta_per_norm * nv
        ua = np.matmul(t.rows32[gi], zz[si, : k + 1, None])[:, :, 0]
        pi, bi = np.divmod(np.flatnonzero(ua >= _down32(lo - self.slack_r * nv)[si, None]), b)
        cs, rows = si[pi], gi[pi] * b + bi  # candidates: state, row of mrows (sorted by state)
        starts, counts = _segments(cs, n)
        if (counts == 0).any():  # cannot happen (the top block's best is kept): be safe
            raise RuntimeError("pruned search lost every candidate of a state")
        sc = np.einsum("cr,cr->c", self.m32[rows], v32[cs])
        if not self.screen:
            return self._pick_many(cs, rows, sc, v32, tol, starts, n)
        top = np.maximum.reduceat(sc, starts).astype(np.float64)
        near = sc >= (top - 2.0 * delta - np.abs(top) * 2.0**-22)[cs]
        cs, rows = cs[near], rows[near]
        starts, _ = _segments(cs, n)  # every state keeps its float32 maximum
        s64 = np.einsum("cr,cr->c", self.mrows[rows], v64[cs])
        return self._pick_many(cs, rows, s64, v64, tol, starts, n)

    def _pick_many(self, cs: np.ndarray, rows: np.ndarray, s: np.ndarray, v: np.ndarray,
                   tol: np.ndarray, starts: np.ndarray, n: int) -> np.ndarray:
        """:meth:`_pick` per state: candidates ``rows`` of states ``cs`` (sorted, every state
        at least once, segments at ``starts``) with scores ``s`` in ``v``'s dtype."""
        top = np.maximum.reduceat(s, starts)
        near = s >= top[cs] - tol[cs]
        cnt = np.add.reduceat(near.astype(np.intp), starts)
        out = np.empty(n, dtype=np.intp)
        one = cnt[cs] == 1
        sel = near & one
        out[cs[sel]] = self.flat_ids[rows[sel]]
        tie = near & ~one
        if tie.any():
            # summed again row by row in one order for all, as _pick: identical columns tie
            # exactly and the first action wins
            ts, tr = cs[tie], rows[tie]
            s2 = (self.mrows[tr] * v[ts]).sum(1)
            st, counts = _segments(ts, n)
            st = st[counts > 0]
            top2 = np.empty(n, dtype=s2.dtype)
            top2[ts[st]] = np.maximum.reduceat(s2, st)
            ids = np.where(s2 == top2[ts], self.flat_ids[tr], np.iinfo(np.intp).max)
            out[ts[st]] = np.minimum.reduceat(ids, st)
        return out

    @staticmethod
    def chunk_rows(kept_blocks: float, block: int, k: int) -> int:
        """States per :meth:`best_many` call: about 2^21 gathered bound elements
        (``kept blocks x block x (k + 1)`` per state), between 64 and 2,048."""
        per = max(kept_blocks, 1.0) * block * (k + 1)
        return int(min(2048, max(64, 2**21 // per)))


def _segments(key: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted ``key`` of values in ``[0, n)`` -> (start of each value's run, count of each
    value)."""
    counts = np.bincount(key, minlength=n)
    return np.cumsum(counts) - counts, counts


def _down32(x: np.ndarray) -> np.ndarray:
    """Float64 thresholds as float32 rounded down: a float32 comparison keeps every value at
    or above the float64 threshold (and costs a third of a float64 one)."""
    return np.nextafter(x.astype(np.float32), np.float32(-np.inf))


def block_rows(matrix: np.ndarray, ids: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The columns of ``matrix (r, P)`` in block order, as rows: ``(G b, r)`` in ``dtype``
    (block ``g`` is rows ``g b .. g b + b - 1``)."""
    return np.ascontiguousarray(matrix.T[ids.ravel()].astype(dtype))


def sample_vectors(cores: list[np.ndarray], lookups: Sequence, n: int, seed: int = 0
                   ) -> np.ndarray:
    """State-side row vectors of ``n`` seeded random states: ``(n, r_s)`` float64.

    Args:
        cores: state-side cores in TT order, ``(r, n_j, r')`` float64.
        lookups: one :class:`~ttdp.runtime._single.AxisLookup` per state TT axis (uniform
            between the first and last node of a continuous axis, over the period of a
            periodic one, a random node of a discrete one).
    """
    g = np.random.default_rng(seed)
    out = np.empty((n, cores[-1].shape[2]))
    for s in range(n):
        v = np.ones(1)
        for c, lk in zip(cores, lookups, strict=True):
            if lk.kind == 2:
                i0, i1, w = lk.locate(lk.nodes[int(g.integers(lk.n))])
            else:
                hi = lk.lo + lk.period if lk.kind == 1 else lk.hi
                i0, i1, w = lk.locate(float(g.uniform(lk.lo, hi)))
            v = (1.0 - w) * (v @ c[:, i0]) + w * (v @ c[:, i1])
        out[s] = v
    return out


def calibrate(matrix: np.ndarray, basis: np.ndarray, ids: np.ndarray, vectors: np.ndarray,
              dtype: np.dtype, ranks: Sequence[int] = RANKS) -> tuple[Pruner | None, dict]:
    """The pruner of the basis rank with the lowest predicted one-state seconds on ``vectors``.

    Args:
        matrix: ``(r, P)`` float64; basis: :func:`eigenbasis` of it; ids: :func:`block_ids`.
        vectors: ``(S, r)`` float64 sample state vectors (:func:`sample_vectors`).
        dtype: the call's NumPy dtype (the margin and the bytes of the exact scores).
        ranks: basis ranks to try (those below ``r``).

    Returns:
        ``(pruner, report)``: the chosen :class:`Pruner` (None when no rank of ``ranks`` is
        below ``r``) and ``{"k", "seconds", "kept_blocks", "candidates"}`` of it (predicted
        seconds of the search, blocks kept and actions scored exactly: means over the samples).
    """
    r = matrix.shape[0]
    dt = np.dtype(dtype)
    mrows = block_rows(matrix, ids, dt)
    g, b = ids.shape
    best: tuple[Pruner | None, dict] = (None, {"seconds": math.inf})
    for k in ranks:
        if k >= r:
            continue
        pr = Pruner(PruneTables(matrix, basis[:, :k], ids), mrows)
        counts = np.empty((len(vectors), 2))
        for i, v in enumerate(vectors.astype(dt)):
            pr.best(v)
            counts[i] = pr.last
        kept, cand = (float(c) for c in counts.mean(0))
        sec = predict_pruned(g, b, k, r, kept, cand, dt.itemsize)
        if sec < best[1]["seconds"]:
            best = (pr, {"k": k, "seconds": sec, "kept_blocks": kept, "candidates": cand})
    return best


def decide_search(search: str, matrix: torch.Tensor, action_grid_tt: Grid,
                  state_cores: list[torch.Tensor], lookups: Sequence, full_elements: int,
                  dtype: torch.dtype, cache: dict) -> tuple[Pruner | None, dict]:
    """The one-state action side of :class:`~ttdp.runtime.PolicyRuntime` for ``dtype``.

    Args:
        search: ``"auto"``, ``"full"`` or ``"pruned"``.
        matrix: ``(r, P)`` float64 action-side matrix; action_grid_tt: the action grid in TT
            order (its blocks); state_cores, lookups: the state side (sample vectors).
        full_elements: elements a full product reads (the matrix or its factored form).
        dtype: the call's dtype. cache: per-runtime dict for the dtype-independent parts
            (and the calibrated pruner of each dtype, for :func:`decide_batch_search`).

    Returns:
        ``(pruner or None, report)``, report ``{"search": "full" | "pruned", "reason", ...}``.
    """
    r, p = (int(n) for n in matrix.shape)
    npd = np.dtype(np.float32 if dtype == torch.float32 else np.float64)
    if search == "full":
        return None, {"search": "full", "reason": "search 'full' requested"}
    if search == "auto" and r * p < PRUNE_MIN:
        return None, {"search": "full", "reason": (
            f"the action-side matrix holds {r * p:,} elements (< {PRUNE_MIN:,}): the full "
            f"product is cheap")}
    if not cache:
        m = matrix.numpy()
        cores = [c.to(torch.float64).numpy() for c in state_cores]
        cache.update(matrix=m, basis=eigenbasis(m), vectors=sample_vectors(
            cores, lookups, N_SAMPLES), ids=block_ids(
            action_grid_tt.shape, [a.is_discrete for a in action_grid_tt.axes]))
    ranks = tuple(k for k in RANKS if k < r) or (r // 2,)
    ids = cache["ids"]
    pruner, rep = calibrate(cache["matrix"], cache["basis"], ids, cache["vectors"], npd, ranks)
    cache[("calibrated", npd.name)] = pruner  # for the batch path, whatever is chosen here
    full_s = predict_full_action(full_elements, npd.itemsize)
    info = {"predicted_seconds": {"full": full_s, "pruned": rep["seconds"]},
            "basis_rank": rep["k"], "blocks": int(ids.shape[0]), "block_size": int(ids.shape[1]),
            "mean_kept_blocks": rep["kept_blocks"], "mean_candidates": rep["candidates"]}
    pred = (f"pruned predicted {1e6 * rep['seconds']:.0f} us vs full {1e6 * full_s:.0f} us "
            f"(action side, {npd.name}, {N_SAMPLES} sample states)")
    if search == "pruned":
        return pruner, {"search": "pruned", "reason": "search 'pruned' requested", **info}
    if rep["seconds"] <= PRUNE_WIN * full_s:
        return pruner, {"search": "pruned", "reason": pred, **info}
    return None, {"search": "full", "reason": pred, **info}


def decide_batch_search(search: str, one_state: dict, pruner: Pruner | None, r: int,
                        n_actions: int) -> tuple[Pruner | None, dict]:
    """The CPU batch path's argmax for one dtype: the pruner (:meth:`Pruner.best_many`) or
    None for the full product, and ``{"search", "reason"[, "chunk", "max_kept"]}``.

    Args:
        search: ``"auto"``, ``"full"`` or ``"pruned"``.
        one_state: :func:`decide_search`'s report for the dtype (its counts on the sample
            states); pruner: the pruner it calibrated (None where it did not calibrate one).
        r, n_actions: the action-side matrix's shape.
    """
    if search == "full" or pruner is None:
        return None, {"search": "full", "reason": one_state["reason"]}
    k, kept, block = one_state["basis_rank"], one_state["mean_kept_blocks"], one_state["block_size"]
    cand = one_state["mean_candidates"]
    info = {"chunk": Pruner.chunk_rows(kept, block, k),
            "max_kept": batch_max_kept(block, k, r, n_actions, cand / max(kept, 1.0))}
    if search == "pruned":
        return pruner, {"search": "pruned", "reason": "search 'pruned' requested", **info}
    wins, why = batch_prune_wins(one_state["blocks"], block, k, r, kept, cand, n_actions)
    return (pruner, {"search": "pruned", "reason": why, **info}) if wins else (
        None, {"search": "full", "reason": why})
