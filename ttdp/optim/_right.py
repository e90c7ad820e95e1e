"""Right environments of the action cores: marginals that score partial assignments, and the tail.

For the action cores ``G_1 .. G_m`` (the axes after the conditioned ones) and a suffix
``j .. m`` with ``T_j`` completions, ``W_j`` is the ``(r_{j-1}, T_j)`` matrix of the suffix
products. A partial contraction ``v`` (a row vector of rank ``r_{j-1}``) then has exact
completion moments

    mean over completions of F      = v @ s_j,             s_j = W_j 1 / T_j
    mean over completions of F^2    = |v @ C_j|^2,         C_j C_j^T = W_j W_j^T / T_j

and interval bounds ``v+ @ hi_j + v- @ lo_j`` (exact for rank 1). All are computed once per
TT, right to left, in float64 (``C_j`` by QR so it is never squared), and cast to the TT's dtype.
"""

from __future__ import annotations

import math

import torch

__all__ = ["RightStats", "right_stats", "suffix_matrix", "unravel_table"]


class RightStats:
    """Per-suffix quantities for ``j = 0 .. m`` (``j = m`` is the empty suffix).

    Attributes:
        C: ``C[j]`` ``(r_{j-1}, c_j)`` with ``C C^T`` the mean of ``W_j W_j^T``.
        s: ``s[j]`` ``(r_{j-1},)`` mean of the suffix products.
        hi, lo: ``(r_{j-1},)`` elementwise upper / lower bounds of the suffix products (exact
            from ``exact_from`` on).
    """

    def __init__(self, C, s, hi, lo) -> None:
        self.C, self.s, self.hi, self.lo = C, s, hi, lo


def suffix_matrix(cores: list[torch.Tensor]) -> torch.Tensor:
    """``(r_0, prod n)`` products of all the given cores, row-major over their indices."""
    w = cores[-1][:, :, 0]
    for c in reversed(cores[:-1]):
        r0, n, r1 = c.shape
        w = (c.reshape(r0 * n, r1) @ w).reshape(r0, n * w.shape[1])
    return w


def unravel_table(sizes: tuple[int, ...], device: torch.device) -> torch.Tensor:
    """``(prod sizes, len(sizes))`` long multi-indices in row-major order (last index fastest)."""
    grids = torch.meshgrid(*[torch.arange(n, device=device) for n in sizes], indexing="ij")
    return torch.stack([g.reshape(-1) for g in grids], dim=1)


def right_stats(cores: list[torch.Tensor], exact_from: int) -> RightStats:
    """Moments and bounds of every suffix of ``cores`` (float64 cores ``(r, n, r')``).

    Args:
        cores: the ``m`` action cores, float64.
        exact_from: suffixes starting at ``j >= exact_from`` are small enough to enumerate;
            their bounds are the exact elementwise max/min.

    Returns:
        :class:`RightStats` with lists of length ``m + 1``.
    """
    m = len(cores)
    dev, dt = cores[0].device, cores[0].dtype
    one = torch.ones(1, device=dev, dtype=dt)
    C = [None] * (m + 1)
    s = [None] * (m + 1)
    hi = [None] * (m + 1)
    lo = [None] * (m + 1)
    C[m], s[m], hi[m], lo[m] = one.reshape(1, 1), one, one, one
    for j in range(m - 1, -1, -1):
        g = cores[j]
        r0, n, _ = g.shape
        mat = torch.einsum("anb,bc->anc", g, C[j + 1]).reshape(r0, -1) / math.sqrt(n)
        rfac = torch.linalg.qr(mat.T, mode="r").R  # mat = R^T Q^T
        C[j] = rfac.T.contiguous()
        s[j] = torch.einsum("anb,b->a", g, s[j + 1]) / n
        if j >= exact_from:
            w = suffix_matrix(cores[j:])
            hi[j], lo[j] = w.amax(dim=1), w.amin(dim=1)
        else:
            a, b = g * hi[j + 1], g * lo[j + 1]
            hi[j] = torch.maximum(a, b).sum(dim=2).amax(dim=1)
            lo[j] = torch.minimum(a, b).sum(dim=2).amin(dim=1)
    return RightStats(C, s, hi, lo)
