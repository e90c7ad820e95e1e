"""The torch batch path of :class:`~ttdp.runtime.PolicyRuntime`, for states on non-CPU devices
(CPU batches go through :mod:`ttdp.runtime._cpu`: 1.8-2.5x faster on the ``quick`` policy, 1.6-2.5x
on a paper-size one, ``benchmarks/RESULTS.md``, ``## Policy runtime``).

Per chunk of states: locate every state axis (:meth:`ttdp.tt.Grid.locate`), read the leading
axes from a precomputed table of the products of their cores over all their node combinations
(one weighted sum of ``2^c`` rows per state, ``c`` the continuous axes among them, via
``embedding_bag``), multiply through the remaining state cores, then score every action with
one GEMM against the action-side matrix and take the argmax.

Kernels (measured on the 2-core CPU with the ``quick`` policy, 1,000 states, 1 thread, under
load): the leading-axes table replaced the first two core products at a 3-4x lower cost in both
dtypes; for the remaining cores ``embedding_bag`` (a fused gather-multiply-add, one call per
interpolation corner) was fastest in float32, :func:`ttdp.tt.kernels.select_mv` (sparse or
dense GEMM) in float64. NumPy's argmax over rows was 5-10x faster than torch's on the CPU.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from ..tt.grid import Grid
from ..tt.kernels import SliceTable, next_index, select_mv

__all__ = ["BatchTables", "LEFT_BUDGET", "flops_per_state"]

#: Most elements of the leading-axes table (16 MiB in float64).
LEFT_BUDGET = 2**21
_MAX_LEFT_AXES = 3
# Elements of the (B, P) score block of one chunk (16 MiB in float64), and the chunk bounds.
_SCORE_BUDGET = 2**21
_MIN_CHUNK, _MAX_CHUNK = 256, 4096


def left_axes(cores: list[torch.Tensor]) -> int:
    """Number of leading state axes to merge into one table (at least 1)."""
    k, size = 1, cores[0].shape[1]
    while k < min(len(cores), _MAX_LEFT_AXES):
        nxt = size * cores[k].shape[1]
        if nxt * cores[k].shape[2] > LEFT_BUDGET:
            break
        k, size = k + 1, nxt
    return k


class BatchTables:
    """Tables for one device and dtype.

    Args:
        cores: state-side cores in TT order, float64, ``(r, n, r')``.
        grid: the state grid in TT order.
        matrix: ``(r_s, P)`` action-side matrix (float64); table: ``(P, m)`` action values.
        device, dtype: where and in which dtype to compute.
    """

    def __init__(self, cores: list[torch.Tensor], grid: Grid, matrix: torch.Tensor,
                 table: torch.Tensor, device: torch.device, dtype: torch.dtype) -> None:
        self.grid, self.dtype = grid, dtype
        k = left_axes(cores)
        left = cores[0][0]  # (n_0, r_1)
        for c in cores[1:k]:
            left = torch.einsum("ar,rbs->abs", left, c).reshape(-1, c.shape[2])
        self.n_left = k
        self.left = left.to(device=device, dtype=dtype).contiguous()
        self.sizes = [c.shape[1] for c in cores[:k]]
        self.nxt = [next_index(a, device) for a in grid.axes]
        self.rest = [SliceTable(c.to(device=device, dtype=dtype), self.nxt[j])
                     for j, c in enumerate(cores[k:], start=k)]
        self.matrix = matrix.to(device=device, dtype=dtype)
        self.table = table.to(device=device, dtype=dtype)
        # Each chunk streams the whole (r_s, P) matrix once: chunks of a few states re-read it
        # from memory over and over (4 MB on the paper's grid); very large ones spill the score
        # block out of cache.
        self.chunk = max(_MIN_CHUNK, min(_MAX_CHUNK, _SCORE_BUDGET // self.matrix.shape[1]))
        self.use_bag = dtype == torch.float32
        self.cpu = torch.device(device).type == "cpu"

    def _leading(self, i0: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        n = i0.shape[0]
        idx = wts = None  # (B, corners) flat row indices and their weights
        for j in range(self.n_left):
            a = i0[:, j : j + 1]
            nx = self.nxt[j]
            cand = a if nx is None else torch.cat([a, nx[a]], 1)
            idx = cand if idx is None else (idx[:, :, None] * self.sizes[j]
                                            + cand[:, None, :]).reshape(n, -1)
            if nx is not None:
                wj = w[:, j : j + 1]
                pair = torch.cat([1.0 - wj, wj], 1)
                wts = pair if wts is None else (wts[:, :, None] * pair[:, None, :]).reshape(n, -1)
        if wts is None:
            return self.left.index_select(0, idx[:, 0])
        return F.embedding_bag(idx, self.left, per_sample_weights=wts, mode="sum")

    def _core(self, v: torch.Tensor, t: SliceTable, a: torch.Tensor,
              w: torch.Tensor | None) -> torch.Tensor:
        if not self.use_bag or t.wide is not None:
            return select_mv(v, t, a, w)
        r = t.r
        out = F.embedding_bag(a.unsqueeze(1) * r + t._ar, t.flat, per_sample_weights=v,
                              mode="sum")
        if w is None:
            return out
        other = F.embedding_bag(t.nxt[a].unsqueeze(1) * r + t._ar, t.flat,
                                per_sample_weights=v, mode="sum")
        return torch.lerp(out, other, w.unsqueeze(1))

    def vectors(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, n)`` projected states in TT order -> ``(B, r_s)`` interpolated left vectors."""
        i0, _, w = self.grid.locate(x, "clamp")
        w = w.to(self.dtype)
        v = self._leading(i0, w)
        for j, t in enumerate(self.rest, start=self.n_left):
            v = self._core(v, t, i0[:, j], None if t.nxt is None else w[:, j])
        return v

    def best(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, n)`` projected states in TT order -> ``(N,)`` long flat argmax indices."""
        n = x.shape[0]
        idx = torch.empty(n, dtype=torch.long, device=x.device)
        for s in range(0, n, self.chunk):
            scores = self.vectors(x[s : s + self.chunk]) @ self.matrix
            if self.cpu:
                # first maximum on ties, as torch.argmax
                idx[s : s + self.chunk] = torch.from_numpy(scores.numpy().argmax(1))
            else:
                idx[s : s + self.chunk] = scores.argmax(1)
        return idx


def flops_per_state(cores: list[torch.Tensor], n_actions: int) -> int:
    """Multiply-adds of one state's exact argmax (2 per interpolated slice, GEMV, scores)."""
    total = n_actions * cores[-1].shape[2]
    for c in cores[1:]:
        total += 2 * c.shape[0] * c.shape[2]
    return int(total)

