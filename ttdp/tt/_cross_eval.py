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

# Linear indices are exact keys while the grid has fewer than 2**62 points; beyond that a point
# is keyed by a 63-bit hash of its multi-index and checked by a second, independent one.
_EXACT_LIMIT = 2**62


# Below this many points the cache is a single sorted array.
_ONE_RUN = 2**16


class BudgetExhausted(Exception):
    """Raised before a call that would exceed ``max_evaluations``; no point was evaluated."""


def _merge(a: torch.Tensor, b: torch.Tensor, *extra: tuple[torch.Tensor, torch.Tensor]) -> tuple:
    """Merge sorted ``a`` with sorted ``b`` (disjoint) in ``O(len(a) + len(b))``; ``extra``
    pairs of payloads follow the same permutation."""
    pos = torch.searchsorted(a, b) + torch.arange(b.shape[0], device=b.device)
    rest = torch.ones(a.shape[0] + b.shape[0], dtype=torch.bool, device=b.device)
    rest[pos] = False
    out = []
    for x, y in ((a, b), *extra):
        z = torch.empty(a.shape[0] + b.shape[0], dtype=x.dtype, device=x.device)
        z[pos] = y
        z[rest] = x
        out.append(z)
    return tuple(out)


class PointCache:
    """Values at grid multi-indices: a few sorted key arrays of geometrically falling size.

    A lookup is a ``searchsorted`` in each; a new batch of points becomes the last array and is
    merged with the arrays before it while they are at most twice its size (a log-structured
    merge), so each point is copied ``O(log(size / batch))`` times, and every operation is a
    handful of vectorized torch calls.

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
        d = len(self.shape)
        if self.exact:
            strides = [math.prod(self.shape[k + 1 :]) for k in range(d)]
            self._mult = torch.tensor(strides, dtype=torch.int64, device=device)[None]
        else:
            g = torch.Generator().manual_seed(0x5EED)
            mult = torch.randint(-(2**62), 2**62, (2, d), generator=g) * 2 + 1
            self._mult = mult.to(device)
        # sorted runs of (keys, check hashes or None where keys are exact, values), each less
        # than half the size of the one before
        self._levels: list[tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]] = []
        self.size = 0

    def keys(self, idx: torch.Tensor) -> torch.Tensor:
        """``(N, d)`` long multi-indices -> ``(N, 2)`` int64: key and check (equal if exact)."""
        k = (idx[:, None, :] * self._mult[None]).sum(dim=2)  # wraps around when hashing
        if self.exact:
            return k.expand(-1, 2)
        return k & (2**63 - 1)

    def lookup(self, keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cached values for ``keys`` (from :meth:`keys`; the first column sorted is fastest).

        Returns:
            ``(found (N,) bool, values (N,))``; values are 0 where not found.
        """
        k0, k1 = keys[:, 0].contiguous(), keys[:, 1]
        found = torch.zeros(k0.shape[0], dtype=torch.bool, device=self.device)
        vals = torch.zeros(k0.shape[0], dtype=self.dtype, device=self.device)
        for lk, lc, lv in self._levels:
            pos = torch.searchsorted(lk, k0).clamp_(max=lk.shape[0] - 1)
            hit = lk[pos] == k0
            if lc is not None:  # hashed keys: the second hash must agree too
                hit &= lc[pos] == k1
            vals = torch.where(hit, lv[pos], vals)
            found |= hit
        return found, vals

    def insert(self, keys: torch.Tensor, values: torch.Tensor) -> None:
        """Store new points: ``keys`` ``(n, 2)`` distinct, sorted by the first column, absent."""
        if keys.shape[0] == 0:
            return
        k0, k1 = keys[:, 0].contiguous(), keys[:, 1].contiguous()
        levels = self._levels
        # Levels shrink by more than half from the first to the last, so a point is copied
        # O(log(size / batch)) times and a lookup searches O(log) sorted arrays; a small cache
        # is one array (a merge costs less than a search per extra array).
        while levels and (levels[-1][0].shape[0] <= 2 * k0.shape[0] or self.size < _ONE_RUN):
            lk, lc, lv = levels.pop()
            if self.exact:  # keys are exact: no second hash to carry
                k0, values = _merge(lk, k0, (lv, values))
            else:
                k0, k1, values = _merge(lk, k0, (lc, k1), (lv, values))
        levels.append((k0, None if self.exact else k1, values))
        self.size += keys.shape[0]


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
        embed: optional positions ``(k,)`` of the requested axes in ``grid``; the other axes
            have a single node, so requests ``(N, k)`` are completed with index 0 there.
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
        embed: tuple[int, ...] | None = None,
    ) -> None:
        self.fn = fn
        self.grid = grid
        self.inputs = inputs
        self.dtype = dtype
        self.device = device
        self.max_batch = max_batch
        self.max_evaluations = max_evaluations
        self.cache = PointCache(grid.shape, device, dtype)
        # node values of all axes in one padded (d, max n) table: points are a single gather
        nmax = max(grid.shape)
        table = torch.zeros(grid.d, nmax, dtype=dtype, device=device)
        for k, ax in enumerate(grid.axes):
            table[k, : ax.n] = ax.node_tensor(device=device, dtype=dtype)
        self._table = table
        self._axes = torch.arange(grid.d, device=device)
        self._embed = None if embed is None else torch.tensor(embed, device=device)
        self.evaluations = 0
        self.calls = 0
        self.requests = 0
        self.seconds = 0.0  # wall time spent inside fn

    def __call__(self, idx: torch.Tensor, distinct: bool = False) -> torch.Tensor:
        """Values at ``idx`` ``(N, d)`` long (``(N, k)`` with ``embed``) -> ``(N,)``.

        ``distinct``: the caller guarantees that no multi-index repeats in ``idx`` (fibers of
        distinct pivots), which skips the deduplication.
        """
        n = idx.shape[0]
        self.requests += n
        if n == 0:
            return torch.zeros(0, dtype=self.dtype, device=self.device)
        if self._embed is not None:
            full = torch.zeros(n, self.grid.d, dtype=torch.long, device=self.device)
            full[:, self._embed] = idx
            idx = full
        keys = self.cache.keys(idx)
        if distinct:
            found, vals = self.cache.lookup(keys)
            miss = (~found).nonzero()[:, 0]
            if miss.numel():
                new = self._evaluate(idx[miss])
                vals[miss] = new
                mk = keys[miss]
                order = mk[:, 0].argsort()
                self.cache.insert(mk[order], new[order])
            return vals
        if self.cache.exact:
            ukeys, inv = torch.unique(keys[:, 0], return_inverse=True)
            ukeys = ukeys[:, None].expand(-1, 2)
        else:
            ukeys, inv = torch.unique(keys, dim=0, return_inverse=True)  # sorted by column 0
        first = torch.empty(ukeys.shape[0], dtype=torch.long, device=self.device)
        first.scatter_(0, inv, torch.arange(n, device=self.device))
        found, vals = self.cache.lookup(ukeys)
        miss = (~found).nonzero()[:, 0]
        if miss.numel():
            new = self._evaluate(idx[first[miss]])
            vals[miss] = new
            self.cache.insert(ukeys[miss], new)
        return vals[inv]

    def _evaluate(self, idx: torch.Tensor) -> torch.Tensor:
        m = idx.shape[0]
        if self.max_evaluations is not None and self.evaluations + m > self.max_evaluations:
            raise BudgetExhausted
        out = torch.empty(m, dtype=self.dtype, device=self.device)
        for s in range(0, m, self.max_batch):
            part = idx[s : s + self.max_batch]
            x = part if self.inputs == "indices" else self._table[self._axes, part]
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
