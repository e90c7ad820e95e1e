"""Refinement of a candidate by coordinate ascent on the interpolated TT.

Between grid nodes the TT is multilinear (interpolated linearly along each axis), so on every
grid cell it is affine in each coordinate and its maximum over the cell, and over any box of
cells, lies at a node. A bounded local search over continuous action coordinates therefore
never needs off-grid points: the exact line search along an axis is the maximum over that
axis's nodes with the other coordinates fixed. Each sweep does that for every refined axis in
turn (a few GEMMs per axis, batched over states), which only ever increases the value.
"""

from __future__ import annotations

import torch

from ..tt.kernels import SliceTable, select_mv

__all__ = ["RefinePlan", "coordinate_ascent"]


class RefinePlan:
    """Tables for :func:`coordinate_ascent` over action cores ``(r, n, r')``.

    Args:
        cores: the (signed) action cores, dtype and device of the search.
        axes: indices of the action axes that may move.
        periodic: per action axis, whether it wraps (for windows).
        window: search nodes within ``+-window`` of the current one (``None``: whole axis).
    """

    def __init__(
        self,
        cores: list[torch.Tensor],
        axes: list[int],
        periodic: list[bool],
        window: int | None = None,
    ) -> None:
        self.m = len(cores)
        self.axes = sorted(set(axes))
        self.periodic = list(periodic)
        self.fwd = [SliceTable(c) for c in cores]
        self.bwd = [SliceTable(c.permute(2, 1, 0)) for c in cores]
        # (r r', n): line values along axis j are (v outer rho) @ quad[j]
        self.quads = [c.permute(0, 2, 1).reshape(-1, c.shape[1]) for c in cores]
        self.sizes = [c.shape[1] for c in cores]
        self.ranks = [(c.shape[0], c.shape[2]) for c in cores]
        dev = cores[0].device
        self.offsets = []
        for n in self.sizes:
            w = None if window is None or 2 * window + 1 >= n else window
            self.offsets.append(None if w is None else torch.arange(-w, w + 1, device=dev))

    def per_state(self) -> int:
        """Largest temporary (elements) one state needs."""
        most = 1
        for j in self.axes:
            r0, r1 = self.ranks[j]
            off = self.offsets[j]
            most = max(most, r0 * r1 + self.sizes[j] if off is None else 2 * len(off) * (r0 + r1))
        return most


def _line(plan: RefinePlan, j: int, v, rho, y):
    """Best node along axis ``j`` (whole axis or window) and the updated prefix vector."""
    off = plan.offsets[j]
    b = v.shape[0]
    if off is None:
        outer = (v.unsqueeze(2) * rho.unsqueeze(1)).reshape(b, -1)
        # The line contains the current node, so its argmax is never worse (ties and rounding
        # are settled by the final comparison in coordinate_ascent).
        best = (outer @ plan.quads[j]).argmax(dim=1)
        return best, select_mv(v, plan.fwd[j], best)
    n, width = plan.sizes[j], off.shape[0]
    cand = y.unsqueeze(1) + off
    cand = torch.remainder(cand, n) if plan.periodic[j] else cand.clamp(0, n - 1)
    ext = select_mv(v.repeat_interleave(width, dim=0), plan.fwd[j], cand.reshape(-1))
    ext = ext.reshape(b, width, -1)
    arg = (ext * rho.unsqueeze(1)).sum(dim=2).argmax(dim=1)
    rows = torch.arange(b, device=v.device)
    return cand[rows, arg], ext[rows, arg]


def coordinate_ascent(
    plan: RefinePlan, left: torch.Tensor, indices: torch.Tensor, values: torch.Tensor, sweeps: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Improve action indices by exact line maximization along the refined axes.

    Args:
        plan: the :class:`RefinePlan`.
        left: ``(B, r)`` conditioned left vectors.
        indices: ``(B, m)`` long starting action indices (the best candidates).
        values: ``(B,)`` their values (as computed by the search).
        sweeps: number of passes over the refined axes (stops early once nothing moves).

    Returns:
        ``(indices, values)``; each state's value is never below its starting value.
    """
    if not plan.axes or sweeps < 1:
        return indices, values
    b, m = indices.shape
    y = indices.clone()
    val = values
    for sweep in range(sweeps):
        rho = [None] * m
        rho[m - 1] = torch.ones(b, 1, dtype=left.dtype, device=left.device)
        for j in range(m - 1, 0, -1):
            rho[j - 1] = select_mv(rho[j], plan.bwd[j], y[:, j])
        check = sweep < sweeps - 1
        before = y.clone() if check else None
        v = left
        for j in range(m):
            if j in plan.axes:
                y[:, j], v = _line(plan, j, v, rho[j], y[:, j])
            else:
                v = select_mv(v, plan.fwd[j], y[:, j])
        val = v[:, 0]
        if check and bool((y == before).all()):
            break
    keep = val >= values
    return torch.where(keep.unsqueeze(1), y, indices), torch.where(keep, val, values)
