"""Function evaluation for TT-Cross: a cache of evaluated grid points and the checked, chunked call.

Every requested point goes through :class:`Evaluator`, which deduplicates the request, looks the
points up in :class:`PointCache` and calls the user function only on the misses, at most
``max_batch`` points per call, so that no grid point is ever evaluated twice in a run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import torch

from .grid import Grid

__all__ = ["PointCache", "Evaluator", "BudgetExhausted"]

# Linear indices are exact keys while the grid has fewer than 2**62 points; beyond that keys are
# 64-bit hashes of the multi-index, checked against the stored multi-index on every hit.
_EXACT_LIMIT = 2**62


class BudgetExhausted(Exception):
    """Raised before a call that would exceed ``max_evaluations``; no point was evaluated."""


class PointCache:
    """Values at grid multi-indices, stored as sorted blocks of int64 keys (searchsorted lookup).

    New points go into a new block; neighbouring blocks of similar size are merged, so a lookup
    touches ``O(log M)`` blocks for ``M`` stored points.

    Args:
        shape: grid shape ``(n_0, ..., n_{d-1})``.
        device: device of keys and values.
        dtype: float dtype of the stored values.
    """

    def __init__(self, shape: tuple[int, ...], device: torch.device, dtype: torch.dtype) -> None:
        self.shape = tuple(shape)
        self.device = device
        self.dtype = dtype
        self.exact = math.prod(self.shape) < _EXACT_LIMIT
        if self.exact:
            strides = [math.prod(self.shape[k + 1 :]) for k in range(len(self.shape))]
            self._mult = torch.tensor(strides, dtype=torch.int64, device=device)
        else:
            g = torch.Generator().manual_seed(0x5EED)
            mult = torch.randint(-(2**62), 2**62, (len(self.shape),), generator=g) * 2 + 1
            self._mult = mult.to(device)
        # blocks of (sorted keys, values, multi-indices or None when keys are exact)
        self._blocks: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]] = []
        self.size = 0

    def keys(self, idx: torch.Tensor) -> torch.Tensor:
        """``(N, d)`` long multi-indices -> ``(N,)`` int64 keys (wrapping products when hashed)."""
        return (idx * self._mult).sum(dim=1)

    def lookup(
        self, keys: torch.Tensor, idx: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Cached values for ``keys`` (rows ``idx`` verify hashed keys).

        Returns:
            ``(found (N,) bool, values (N,))``; values are 0 where not found.
        """
        found = torch.zeros(keys.shape[0], dtype=torch.bool, device=self.device)
        vals = torch.zeros(keys.shape[0], dtype=self.dtype, device=self.device)
        for bk, bv, brow in self._blocks:
            pos = torch.searchsorted(bk, keys).clamp_(max=bk.shape[0] - 1)
            hit = (bk[pos] == keys) & ~found
            if brow is not None:
                hit &= (brow[pos] == idx).all(dim=1)
            vals = torch.where(hit, bv[pos], vals)
            found |= hit
        return found, vals

    def insert(self, keys: torch.Tensor, values: torch.Tensor, idx: torch.Tensor) -> None:
        """Store new points (keys not yet present)."""
        if keys.numel() == 0:
            return
        order = torch.argsort(keys)
        rows = None if self.exact else idx[order].to(torch.int32)
        self._blocks.append((keys[order], values[order], rows))
        self.size += keys.shape[0]
        blocks = self._blocks
        while len(blocks) > 1 and blocks[-2][0].shape[0] <= 2 * blocks[-1][0].shape[0]:
            (k1, v1, r1), (k2, v2, r2) = self._blocks[-2], self._blocks[-1]
            k = torch.cat([k1, k2])
            order = torch.argsort(k, stable=True)
            r = None if r1 is None else torch.cat([r1, r2])[order]
            self._blocks[-2:] = [(k[order], torch.cat([v1, v2])[order], r)]


class Evaluator:
    """Checked, cached, chunked calls of the user function on grid multi-indices.

    Args:
        fn: ``fn(x) -> (N,)``; ``x`` is ``(N, d)`` float grid values (``inputs="points"``) or
            ``(N, d)`` long indices (``inputs="indices"``).
        grid: the grid.
        inputs: ``"points"`` or ``"indices"``.
        dtype, device: of the values (and of the points passed to ``fn``).
        max_batch: most points per call of ``fn``.
        max_evaluations: budget of real evaluations, or ``None``.
    """

    def __init__(
        self,
        fn: Callable[[torch.Tensor], torch.Tensor],
        grid: Grid,
        *,
        inputs: str,
        dtype: torch.dtype,
        device: torch.device,
        max_batch: int,
        max_evaluations: int | None,
    ) -> None:
        self.fn = fn
        self.grid = grid
        self.inputs = inputs
        self.dtype = dtype
        self.device = device
        self.max_batch = max_batch
        self.max_evaluations = max_evaluations
        self.cache = PointCache(grid.shape, device, dtype)
        self.evaluations = 0
        self.calls = 0
        self.requests = 0
        self.seconds = 0.0  # wall time spent inside fn

    def __call__(self, idx: torch.Tensor) -> torch.Tensor:
        """Values at ``idx`` ``(N, d)`` long -> ``(N,)`` (dtype/device of the evaluator)."""
        n = idx.shape[0]
        self.requests += n
        if n == 0:
            return torch.zeros(0, dtype=self.dtype, device=self.device)
        keys = self.cache.keys(idx)
        if self.cache.exact:
            ukeys, inv = torch.unique(keys, return_inverse=True)
            first = torch.empty(ukeys.shape[0], dtype=torch.long, device=self.device)
            first.scatter_(0, inv, torch.arange(n, device=self.device))
            uidx = idx[first]
        else:  # hashed keys may collide: deduplicate by rows
            uidx, inv = torch.unique(idx, dim=0, return_inverse=True)
            ukeys = self.cache.keys(uidx)
        found, vals = self.cache.lookup(ukeys, uidx)
        miss = (~found).nonzero()[:, 0]
        if miss.numel():
            new = self._evaluate(uidx[miss])
            vals[miss] = new
            self.cache.insert(ukeys[miss], new, uidx[miss])
        return vals[inv]

    def _evaluate(self, idx: torch.Tensor) -> torch.Tensor:
        m = idx.shape[0]
        if self.max_evaluations is not None and self.evaluations + m > self.max_evaluations:
            raise BudgetExhausted
        out = torch.empty(m, dtype=self.dtype, device=self.device)
        for s in range(0, m, self.max_batch):
            part = idx[s : s + self.max_batch]
            x = part if self.inputs == "indices" else self.grid.values(part, dtype=self.dtype)
            t0 = time.perf_counter()
            y = self.fn(x)
            self.seconds += time.perf_counter() - t0
            self.calls += 1
            out[s : s + part.shape[0]] = self._check(y, x, part)
        self.evaluations += m
        return out

    def _check(self, y: object, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        n = x.shape[0]
        if not isinstance(y, torch.Tensor):
            try:
                y = torch.as_tensor(y)
            except (TypeError, ValueError, RuntimeError):
                raise TypeError(
                    f"argument 'fn': must return a tensor of shape ({n},), got {type(y).__name__}"
                ) from None
        if tuple(y.shape) != (n,):
            raise ValueError(
                f"argument 'fn': must return shape (N,) = ({n},) for input of shape "
                f"{tuple(x.shape)}, got {tuple(y.shape)}"
            )
        if y.is_complex() or y.dtype == torch.bool:
            raise TypeError(f"argument 'fn': must return real values, got dtype {y.dtype}")
        y = y.to(device=self.device, dtype=self.dtype)
        bad = ~torch.isfinite(y)
        if bool(bad.any()):
            i = int(bad.nonzero()[0, 0])
            pts = self.grid.values(idx[i : i + 1], dtype=torch.float64)[0].tolist()
            raise ValueError(
                f"argument 'fn': returned {y[i].item()} at the point {pts} "
                f"(multi-index {idx[i].tolist()}); fn must be finite on the whole grid"
            )
        return y
