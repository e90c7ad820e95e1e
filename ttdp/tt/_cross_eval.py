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
# is identified by two independent 63-bit hashes of its multi-index (a 126-bit fingerprint).
_EXACT_LIMIT = 2**62
_FIB = -7046029254386353131  # 2**64 / golden ratio, as int64: Fibonacci hashing of keys to slots
_EMPTY = -1


class BudgetExhausted(Exception):
    """Raised before a call that would exceed ``max_evaluations``; no point was evaluated."""


class PointCache:
    """Values at grid multi-indices in an open-addressing hash table (linear probing, torch ops).

    Lookups and inserts are vectorized over the batch; each probing round handles the points
    still unresolved, and the table doubles at load 1/2, so both cost ``O(N)`` on average.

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
        self.size = 0
        self._alloc(2**12)

    def _alloc(self, capacity: int) -> None:
        self._bits = capacity.bit_length() - 1
        self._keys = torch.full((capacity,), _EMPTY, dtype=torch.int64, device=self.device)
        self._check = None if self.exact else torch.zeros_like(self._keys)
        self._vals = torch.zeros(capacity, dtype=self.dtype, device=self.device)

    def keys(self, idx: torch.Tensor) -> torch.Tensor:
        """``(N, d)`` long multi-indices -> ``(N, 1)`` exact keys or ``(N, 2)`` hashes (>= 0)."""
        k = (idx[:, None, :] * self._mult[None]).sum(dim=2)  # wraps around when hashing
        return k if self.exact else k & (2**63 - 1)

    def _slots(self, key: torch.Tensor) -> torch.Tensor:
        return ((key * _FIB) >> (64 - self._bits)) & ((1 << self._bits) - 1)

    def _probe(self, keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Slot of each key, or the first empty slot on its probe path; and whether found."""
        k0 = keys[:, 0]
        slot = self._slots(k0)
        found = torch.zeros(k0.shape[0], dtype=torch.bool, device=self.device)
        todo = torch.arange(k0.shape[0], device=self.device)
        mask = (1 << self._bits) - 1
        while todo.numel():
            s = slot[todo]
            tk = self._keys[s]
            hit = tk == k0[todo]
            if self._check is not None:
                hit &= self._check[s] == keys[todo, 1]
            found[todo[hit]] = True
            more = ~hit & (tk != _EMPTY)
            todo = todo[more]
            slot[todo] = (slot[todo] + 1) & mask
        return slot, found

    def lookup(self, keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Cached values for ``keys`` (from :meth:`keys`).

        Returns:
            ``(found (N,) bool, values (N,))``; values are 0 where not found.
        """
        slot, found = self._probe(keys)
        vals = torch.where(found, self._vals[slot], torch.zeros((), dtype=self.dtype))
        return found, vals

    def insert(self, keys: torch.Tensor, values: torch.Tensor) -> None:
        """Store new points (distinct keys, none present yet)."""
        n = keys.shape[0]
        if n == 0:
            return
        if 2 * (self.size + n) > self._keys.shape[0]:
            cap = self._keys.shape[0]
            while 2 * (self.size + n) > cap:
                cap *= 2
            used = self._keys != _EMPTY
            old_k = self._keys[used]
            old_c = None if self._check is None else self._check[used]
            old_v = self._vals[used]
            self._alloc(cap)
            if old_k.numel():
                ok = old_k[:, None] if old_c is None else torch.stack([old_k, old_c], 1)
                self._place(ok, old_v)
        self._place(keys, values)
        self.size += n

    def _place(self, keys: torch.Tensor, values: torch.Tensor) -> None:
        k0 = keys[:, 0]
        slot = self._slots(k0)
        todo = torch.arange(k0.shape[0], device=self.device)
        mask = (1 << self._bits) - 1
        while todo.numel():
            s = slot[todo]
            free = self._keys[s] == _EMPTY
            cand, cs = todo[free], s[free]
            # several keys may aim at one free slot: the first in order wins it
            uniq, inv = torch.unique(cs, return_inverse=True)
            first = torch.full((uniq.shape[0],), k0.shape[0], dtype=torch.long,
                               device=self.device)
            first.scatter_reduce_(0, inv, cand, "amin")
            self._keys[uniq] = k0[first]
            self._vals[uniq] = values[first]
            if self._check is not None:
                self._check[uniq] = keys[first, 1]
            won = torch.zeros(k0.shape[0], dtype=torch.bool, device=self.device)
            won[first] = True
            todo = todo[~won[todo]]
            slot[todo] = (slot[todo] + 1) & mask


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
        if keys.shape[1] == 1:
            ukeys, inv = torch.unique(keys[:, 0], return_inverse=True)
            ukeys = ukeys[:, None]
        else:
            ukeys, inv = torch.unique(keys, dim=0, return_inverse=True)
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
