"""The CPU batch path of :class:`~ttdp.runtime.PolicyRuntime`: NumPy index work, grouped GEMMs.

A state-side core contracted at per-state nodes is a batch of different ``(r,) @ (r, r')``
products, which every gather-based kernel runs at memory speed (a slice read per state). Here
the states of a chunk are sorted by their node on the axis (a radix sort of small integers) and
each node's states go through one GEMM with the slice pair ``[G_i, G_{i+1}]`` ``(r, 2 r')``,
then one lerp: a few GEMMs per axis, no slice is copied. Per chunk:

1. locate every state axis (:func:`numpy.searchsorted` or the uniform formula, as
   :meth:`ttdp.tt.Axis.locate`);
2. read the leading axes from the table of their cores' products over all their node
   combinations (a weighted sum of ``2^c`` rows per state, ``c`` the continuous ones);
3. the remaining cores by the grouped GEMMs above (the rows stay in the order of the last sort;
   one permutation at the end puts them back);
4. when the last state axis is discrete (the pusher's face), its core was merged into the
   action-side matrix on load, ``(n_last, r, P)``: one GEMM per value scores every action;
   otherwise one ``(B, r_s) @ (r_s, P)`` GEMM;
5. NumPy's argmax per row (first maximum on ties, as :func:`torch.argmax`). In float64 the
   final product is screened in float32 (half the cost) and only the actions within its
   rounding bound of the best are re-scored in float64 (:meth:`CpuPlan._screen`): the same
   argmax as a float64 product.

Where the runtime's cost model says so (a large action grid whose advantage TT is smooth in the
actions, e.g. the ``paper`` preset's), steps 4-5 are instead the exact pruned search of
:meth:`ttdp.runtime._prune.Pruner.best_many` on the ``(r_s, P)`` matrix (the face core then
is an ordinary stage): the same argmax without most of the product.

Measured in ``benchmarks/bench_policy.py`` (see ``benchmarks/RESULTS.md``, ``## Policy runtime``).
GEMMs of at least :data:`_TORCH_ROWS` rows go through :func:`torch.mm` (its thread setting
applies); smaller ones through NumPy, whose per-call cost is a few times lower.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from ..tt.grid import Axis, Grid
from ._batch import LEFT_BUDGET
from ._batch import left_axes as _n_left
from ._prune import Pruner

__all__ = ["CpuPlan", "LEFT_BUDGET", "RIGHT_BUDGET"]

#: Most elements of the action-side matrix merged with a discrete last state axis.
RIGHT_BUDGET = 2**25
# Elements of one block of scores (the final GEMMs run in blocks of rows, 16 MiB in float64:
# in cache for the argmax), and the block bounds.
_SCORE_BUDGET = 2**21
_MIN_CHUNK, _MAX_CHUNK = 64, 1024
# States per pass through the state-side cores: the more states share a node, the more each
# slice read from memory is reused (on 200-node axes, slices do not fit in cache).
_STATE_CHUNK = 16384
_TORCH_ROWS = 96


class _Locator:
    """``(i0, w)`` of one axis for a NumPy column, the arithmetic of :meth:`Axis.locate`."""

    def __init__(self, axis: Axis, dtype: np.dtype) -> None:
        self.n = axis.n
        self.discrete, self.periodic = axis.is_discrete, axis.periodic
        self.uniform = axis.is_uniform
        nodes = np.asarray(axis.nodes, dtype=np.float64)
        if self.discrete:
            self.sort = np.argsort(nodes, kind="stable")
            self.sorted = nodes[self.sort].astype(dtype)
            return
        self.nodes = nodes.astype(dtype)
        self.lo, self.hi = float(nodes[0]), float(nodes[-1])  # Python floats keep the dtype
        if self.periodic:
            self.period = float(axis.period)
            self.h = self.period / self.n
            ext = np.append(nodes, nodes[0] + self.period).astype(dtype)
            self.gap = ext[1:] - ext[:-1]
        else:
            self.h = (self.hi - self.lo) / (self.n - 1)
            self.gap = self.nodes[1:] - self.nodes[:-1]

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``x``: ``(B,)`` values (discrete ones are choices, checked by the caller)."""
        if self.discrete:
            pos = _clamp_(np.searchsorted(self.sorted, x), 0, self.n - 1)
            return self.sort[pos], None
        if self.periodic:
            if self.uniform:
                u = np.mod((x - self.lo) / self.h, self.n)
                i0 = _clamp_(np.floor(u).astype(np.intp), 0, self.n - 1)
                return i0, _clamp_(u - i0.astype(u.dtype), 0.0, 1.0)
            xr = self.lo + np.mod(x - self.lo, self.period)
            i0 = _clamp_(np.searchsorted(self.nodes, xr, side="right") - 1, 0, self.n - 1)
        else:
            xr = np.minimum(np.maximum(x, self.lo), self.hi)
            if self.uniform:
                u = (xr - self.lo) / self.h
                i0 = _clamp_(np.floor(u).astype(np.intp), 0, self.n - 2)
                return i0, _clamp_(u - i0.astype(u.dtype), 0.0, 1.0)
            i0 = _clamp_(np.searchsorted(self.nodes, xr, side="right") - 1, 0, self.n - 2)
        return i0, _clamp_((xr - self.nodes[i0]) / self.gap[i0], 0.0, 1.0)


def _clamp_(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``x`` clipped to ``[lo, hi]`` in place (``x`` a temporary; no NaN here): two ufunc calls,
    a few times cheaper than :func:`numpy.clip`'s wrapper at these sizes."""
    np.maximum(x, lo, out=x)
    return np.minimum(x, hi, out=x)


def _mm(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    if a.shape[0] >= _TORCH_ROWS:
        torch.mm(torch.from_numpy(a), torch.from_numpy(b), out=torch.from_numpy(out))
    else:
        np.matmul(a, b, out=out)


class CpuPlan:
    """Tables of one dtype for the CPU batch path.

    Args:
        cores: state-side cores in TT order, float64 ``(r, n, r')``.
        grid: the state grid in TT order.
        matrix: ``(r_s, P)`` action-side matrix (float64).
        dtype: ``torch.float64`` or ``torch.float32``.
        pruner: the exact pruned search of this dtype for the argmax
            (:meth:`~ttdp.runtime._prune.Pruner.best_many`, ``prune_chunk`` states per call;
            a state keeping more than ``max_kept`` blocks gets the full product), or None for
            the full product.
    """

    def __init__(self, cores: list[torch.Tensor], grid: Grid, matrix: torch.Tensor,
                 dtype: torch.dtype, pruner: Pruner | None = None, prune_chunk: int = 1024,
                 max_kept: int | None = None) -> None:
        npd = np.dtype(np.float32 if dtype == torch.float32 else np.float64)
        self.npd, self.n_actions = npd, int(matrix.shape[1])
        self.locators = [_Locator(a, npd) for a in grid.axes]
        ns = len(cores)
        self.pruner, self.prune_chunk, self.max_kept = pruner, prune_chunk, max_kept
        # a discrete last axis (with more axes before it) is merged into the action side,
        # unless the pruned search takes the argmax (it works on the (r_s, P) matrix itself)
        last = grid.axes[-1]
        self.merged = (pruner is None and ns > 1 and last.is_discrete
                       and last.n * cores[-1].shape[0] * matrix.shape[1] <= RIGHT_BUDGET)
        body = cores[:-1] if self.merged else cores
        k = _n_left(body)
        left = cores[0][0]
        for c in cores[1:k]:
            left = torch.einsum("ar,rbs->abs", left, c).reshape(-1, c.shape[2])
        self.n_left, self.sizes = k, [c.shape[1] for c in cores[:k]]
        self.left = np.ascontiguousarray(left.numpy().astype(npd))
        self._left_t = torch.from_numpy(self.left)
        self.stages = []  # (TT axis, slices (n, r or 2 r, r'))
        for j in range(k, len(body)):
            perm = cores[j].permute(1, 0, 2)  # (n, r, r')
            if not grid.axes[j].is_discrete:
                # slice i above its partner i + 1 (0 after the last: periodic axes wrap)
                nxt = (torch.arange(perm.shape[0]) + 1) % perm.shape[0]
                perm = torch.cat([perm, perm[nxt]], dim=1)  # (n, 2 r, r')
            self.stages.append((j, np.ascontiguousarray(perm.numpy().astype(npd))))
        if self.merged:
            right = torch.einsum("rfs,sp->frp", cores[-1], matrix)  # (n_last, r, P)
            self.right = np.ascontiguousarray(right.numpy().astype(npd))
        else:
            self.matrix = np.ascontiguousarray(matrix.numpy().astype(npd))
        p = self.n_actions
        self.chunk = max(_MIN_CHUNK, min(_MAX_CHUNK, _SCORE_BUDGET // p))
        # float64 argmax: screen in float32, then exact float64 among the near-best (_screen)
        self.screen = npd == np.float64 and p > 1
        if self.screen:
            mats = self.right if self.merged else self.matrix[None]
            self._mats32 = mats.astype(np.float32)
            self._colmax = np.abs(mats).max(axis=2)  # (values, r): max over actions
            r = mats.shape[1]
            self._tol = 2.2 * (r + 4) * 2.0**-24

    # ----- stages --------------------------------------------------------------------------
    def _leading(self, i0: list, w: list) -> np.ndarray:
        # corners as lists of (B,) columns: cheaper than 2-D concatenations at these sizes
        idx: list[np.ndarray] = [i0[0] * 0]
        wts: list[np.ndarray] | None = None
        for j in range(self.n_left):
            a, size = i0[j], self.sizes[j]
            if w[j] is None:
                idx = [c * size + a for c in idx]
                continue
            b = a + 1
            if self.locators[j].periodic:
                b[b == size] = 0
            wj = w[j].astype(self.npd, copy=False)
            idx = [c * size + e for c in idx for e in (a, b)]
            pair = (1.0 - wj, wj)
            wts = list(pair) if wts is None else [c * e for c in wts for e in pair]
        if wts is None:
            return self.left[idx[0]]
        # a fused gather and weighted sum: 3-5x faster than NumPy's gather then einsum
        out = F.embedding_bag(torch.from_numpy(np.stack(idx, 1)), self._left_t, mode="sum",
                              per_sample_weights=torch.from_numpy(np.stack(wts, 1)))
        return out.numpy()

    def _core(self, v: np.ndarray, slices: np.ndarray, key: np.ndarray,
              w: np.ndarray | None) -> np.ndarray:
        """Rows sorted by node ``key``: ``v[b] @ ((1 - w[b]) G[i] + w[b] G[i + 1])``,
        as ``[(1 - w) v, w v] @ [G_i; G_{i+1}]`` (the weights on the ``r`` inputs, not on the
        ``r'`` outputs: no lerp pass after the GEMM)."""
        if w is not None:
            r = v.shape[1]
            vw = np.empty((v.shape[0], 2 * r), dtype=self.npd)
            np.multiply(v, w[:, None], out=vw[:, r:])
            np.subtract(v, vw[:, r:], out=vw[:, :r])
            v = vw
        u = np.empty((v.shape[0], slices.shape[2]), dtype=self.npd)
        s = 0
        for k, e in _groups(key):
            _mm(v[s:e], slices[k], u[s:e])
            s = e
        return u

    def _run(self, x: np.ndarray, want_scores: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(B, n)`` projected states (TT order) -> (argmax ``(B,)`` or scores ``(B, P)``, in
        the row order ``rows``; ``rows``)."""
        i0, w = zip(*(loc.locate(x[:, j]) for j, loc in enumerate(self.locators)), strict=True)
        v = self._leading(list(i0), list(w))
        b = x.shape[0]
        rows = np.arange(b)
        for j, slices in self.stages:
            n = slices.shape[0]
            key = i0[j][rows]
            order = np.argsort(key.astype(np.int16 if n < 2**15 else np.intp), kind="stable")
            rows, v = rows[order], v[order]
            wj = None if w[j] is None else w[j][rows].astype(self.npd, copy=False)
            v = self._core(v, slices, key[order], wj)
        if not self.merged:
            return self._final(np.ascontiguousarray(v), [(None, b)], want_scores), rows
        # one more sort, by the merged axis (sorting the last core's groups by (value, node)
        # instead costs more GEMM calls than this sort saves)
        key = i0[-1][rows]
        order = np.argsort(key.astype(np.int16), kind="stable")
        rows, v, key = rows[order], v[order], key[order]
        return self._final(v, _groups(key), want_scores), rows

    def _final(self, v: np.ndarray, groups: list[tuple[int | None, int]],
               want_scores: bool) -> np.ndarray:
        """Scores (or their argmax) of rows ``v`` ``(B, r)``, grouped by the merged last axis
        value (``None``: the plain matrix). With a pruner the argmax is its search, and the
        full product (:meth:`_product`) only for the states where it keeps more than
        :attr:`max_kept` blocks."""
        if self.pruner is None or want_scores:
            return self._product(v, groups, want_scores)
        out = np.empty(v.shape[0], dtype=np.intp)
        for lo in range(0, v.shape[0], self.prune_chunk):
            out[lo : lo + self.prune_chunk] = self.pruner.best_many(
                v[lo : lo + self.prune_chunk], self.max_kept)
        heavy = np.flatnonzero(out < 0)  # states where pruning would cost more
        if heavy.size:
            out[heavy] = self._product(v[heavy], [(None, heavy.size)], False)
        return out

    def _product(self, v: np.ndarray, groups: list[tuple[int | None, int]],
                 want_scores: bool) -> np.ndarray:
        """:meth:`_final` by the full product, in blocks of :attr:`chunk` rows: the block of
        scores stays in cache for the argmax, the matrix is read once per block."""
        b = v.shape[0]
        out = (np.empty((b, self.n_actions), dtype=self.npd) if want_scores
               else np.empty(b, dtype=np.intp))
        block = None if want_scores else np.empty((self.chunk, self.n_actions), dtype=self.npd)
        screen = self.screen and not want_scores
        if screen:
            block = np.empty((self.chunk, self.n_actions), dtype=np.float32)
        s = 0
        for k, e in groups:
            mat = self.matrix if k is None else self.right[k]
            for lo in range(s, e, self.chunk):
                hi = min(lo + self.chunk, e)
                if want_scores:
                    _mm(v[lo:hi], mat, out[lo:hi])
                elif screen:
                    out[lo:hi] = self._screen(v[lo:hi], 0 if k is None else k, mat,
                                              block[: hi - lo])
                else:
                    _mm(v[lo:hi], mat, block[: hi - lo])
                    out[lo:hi] = block[: hi - lo].argmax(1)
            s = e
        return out

    def _screen(self, v: np.ndarray, k: int, mat: np.ndarray, block: np.ndarray) -> np.ndarray:
        """Float64 argmax of ``v @ mat`` from a float32 product (half the GEMM's cost) and an
        exact float64 pass over the actions within its error bound of the float32 maximum.

        With ``u = 2^-24``, the float32 score of every action is within
        ``delta = (r + 3) u sum_k |v_k| max_p |M_kp|`` of the float64 one (rounding of ``v``,
        of ``M`` and of an ``r``-term dot product in any order), so the float64 argmax is among
        the actions scoring at least ``max - 2 delta`` in float32; usually it is the only one.
        Those candidates are scored in float64 and the first maximum is taken.
        """
        _mm(v.astype(np.float32), self._mats32[k], block)
        b = block.shape[0]
        ar = np.arange(b)
        best = block.argmax(1)
        top = block[ar, best].astype(np.float64)
        thr = top - self._tol * (np.abs(v) @ self._colmax[k])
        # rounded down, so the float32 comparison keeps every candidate
        thr32 = np.nextafter(thr.astype(np.float32), np.float32(-np.inf))
        block[ar, best] = -np.inf  # the block is scratch: the runner-up decides
        multi = np.flatnonzero(block.max(1) >= thr32)
        if multi.size:
            rr, pp = np.nonzero(block[multi] >= thr32[multi, None])
            rr = np.concatenate([rr, np.arange(multi.size)])
            pp = np.concatenate([pp, best[multi]])
            vals = np.einsum("ij,ji->i", v[multi[rr]], mat[:, pp])
            order = np.lexsort((pp, -vals, rr))  # per row: the largest, then the first
            first = np.ones(order.shape[0], dtype=bool)
            first[1:] = rr[order][1:] != rr[order][:-1]
            sel = order[first]
            best[multi[rr[sel]]] = pp[sel]
        return best

    # ----- entry points --------------------------------------------------------------------
    def best(self, x: np.ndarray) -> np.ndarray:
        """``(N, n)`` projected states in TT order (dtype of the plan) -> ``(N,)`` flat argmax
        indices (intp; the first maximum on ties)."""
        out = np.empty(x.shape[0], dtype=np.intp)
        for s in range(0, x.shape[0], _STATE_CHUNK):
            idx, rows = self._run(x[s : s + _STATE_CHUNK], False)
            out[s + rows] = idx
        return out

    def scores(self, x: np.ndarray) -> np.ndarray:
        """``(N, n)`` projected states in TT order -> ``(N, P)`` ``A(s, a)`` for every action."""
        out = np.empty((x.shape[0], self.n_actions), dtype=self.npd)
        for s in range(0, x.shape[0], _STATE_CHUNK):
            scores, rows = self._run(x[s : s + _STATE_CHUNK], True)
            out[s + rows] = scores
        return out


def _groups(key: np.ndarray) -> list[tuple[int, int]]:
    """Sorted ``key`` -> ``(value, end)`` of each run of equal values."""
    if key.shape[0] == 0:
        return []
    cut = np.flatnonzero(key[1:] != key[:-1]) + 1
    ends = np.append(cut, key.shape[0])
    return list(zip(key[ends - 1].tolist(), ends.tolist(), strict=True))
