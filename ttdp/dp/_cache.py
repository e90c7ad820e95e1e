"""A grow-only map from flat grid indices to rows of values, kept as sorted tensors.

Used to compute ``pi^k(s)`` (a TTGO argmax plus one model step) once per grid state within an
iteration, although the ``n_v`` value crosses of that iteration ask for overlapping states.
Lookup is a ``searchsorted`` on the device; no Python loop over entries.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = ["RowCache", "flat_index"]


def flat_index(indices: torch.Tensor, shape: tuple[int, ...]) -> torch.Tensor:
    """``(N, d)`` long multi-indices -> ``(N,)`` long C-order flat indices."""
    flat = torch.zeros(indices.shape[0], dtype=torch.long, device=indices.device)
    for k, n in enumerate(shape):
        flat = flat * n + indices[:, k]
    return flat


class RowCache:
    """Rows ``(w,)`` of floats keyed by int64 keys.

    Args:
        width: number of floats per row.
        dtype, device: of the stored rows.
    """

    def __init__(self, width: int, *, dtype: torch.dtype, device: torch.device) -> None:
        self.keys = torch.empty(0, dtype=torch.long, device=device)
        self.rows = torch.empty(0, width, dtype=dtype, device=device)
        self.hits = 0  # requested rows served without computing
        self.misses = 0  # rows computed (distinct keys)

    def __len__(self) -> int:
        return int(self.keys.shape[0])

    def get_or_compute(
        self, keys: torch.Tensor, compute: Callable[[torch.Tensor], torch.Tensor]
    ) -> torch.Tensor:
        """Rows for ``keys (N,)``; ``compute(mask (N,) bool) -> (M, width)`` fills the misses
        (rows of ``keys[mask]``, in that order) and its results are stored."""
        n = keys.shape[0]
        out = torch.empty(n, self.rows.shape[1], dtype=self.rows.dtype, device=self.rows.device)
        if len(self):
            pos = torch.searchsorted(self.keys, keys).clamp_(max=len(self) - 1)
            hit = self.keys[pos] == keys
            out[hit] = self.rows[pos[hit]]
        else:
            hit = torch.zeros(n, dtype=torch.bool, device=keys.device)
        miss = ~hit
        n_miss = int(miss.sum())
        if n_miss == 0:
            self.hits += n
        else:
            # Duplicates within one batch are computed once.
            uk, inv = torch.unique(keys[miss], return_inverse=True)
            first = torch.full((uk.shape[0],), n, dtype=torch.long, device=keys.device)
            idx_miss = miss.nonzero().squeeze(1)
            first.scatter_reduce_(0, inv, idx_miss, reduce="amin")
            mask = torch.zeros(n, dtype=torch.bool, device=keys.device)
            mask[first] = True
            self.misses += uk.shape[0]
            self.hits += n - uk.shape[0]
            rows_u = compute(mask)  # rows in the order of keys[mask] = order of `first` sorted
            order = torch.argsort(first)
            rows_by_uk = torch.empty_like(rows_u)
            rows_by_uk[order] = rows_u
            out[miss] = rows_by_uk[inv]
            all_k = torch.cat([self.keys, uk])
            all_r = torch.cat([self.rows, rows_by_uk])
            srt = torch.argsort(all_k)
            self.keys, self.rows = all_k[srt], all_r[srt]
        return out
