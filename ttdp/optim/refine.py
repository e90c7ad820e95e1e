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

from ._kernels import SliceTable, select_mv

__all__ = ["RefinePlan", "coordinate_ascent"]


class RefinePlan:
    """Tables for :func:`coordinate_ascent` over action cores ``(r, n, r')``.

    Args:
        cores: the (signed) action cores, dtype and device of the search.
        axes: indices of the action axes that may move.
    """

    def __init__(self, cores: list[torch.Tensor], axes: list[int]) -> None:
        self.m = len(cores)
        self.axes = sorted(set(axes))
        self.fwd = [SliceTable(c) for c in cores]
        self.bwd = [SliceTable(c.permute(2, 1, 0)) for c in cores]
        self.mats = [c.reshape(c.shape[0], -1) for c in cores]
        self.sizes = [c.shape[1] for c in cores]
        self.ranks = [c.shape[2] for c in cores]

    def per_state(self) -> int:
        """Largest temporary (elements) one state needs."""
        return max([1] + [self.sizes[j] * self.ranks[j] for j in self.axes])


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
                n, r1 = plan.sizes[j], plan.ranks[j]
                line = torch.bmm((v @ plan.mats[j]).reshape(b, n, r1), rho[j].unsqueeze(2))
                # The line contains the current node, so its argmax is never worse (ties and
                # rounding are settled by the final comparison below).
                y[:, j] = line.squeeze(2).argmax(dim=1)
            v = select_mv(v, plan.fwd[j], y[:, j])
        val = v[:, 0]
        if check and bool((y == before).all()):
            break
    keep = val >= values
    return torch.where(keep.unsqueeze(1), y, indices), torch.where(keep, val, values)
