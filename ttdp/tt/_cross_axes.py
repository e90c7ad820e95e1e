"""Single-node axes in ``cross``: the interpolation runs without them, and they come back as
identity cores.

An axis with one node would lock the ranks of both neighbouring bonds (each bounded by the
other), so the run works on the grid of the other axes.
"""

from __future__ import annotations

import torch

from .grid import Grid
from .tensor import TT

__all__ = ["squeeze", "unsqueeze"]


def squeeze(tt: TT, keep: tuple[int, ...], grid: Grid) -> TT:
    """The TT on the axes ``keep`` only: single-node cores are multiplied into a neighbour."""
    if len(keep) == tt.d:
        return tt
    cores: list[torch.Tensor] = []
    carry: torch.Tensor | None = None  # (r, r') matrix of dropped cores not yet absorbed
    for k, c in enumerate(tt.cores):
        if k in keep:
            if carry is not None:
                c = torch.einsum("ab,bnc->anc", carry, c)
                carry = None
            cores.append(c)
        else:
            m = c[:, 0, :]
            if cores and k > keep[-1]:  # trailing singletons: absorb into the last kept core
                cores[-1] = torch.einsum("anb,bc->anc", cores[-1], m)
            else:
                carry = m if carry is None else carry @ m
    return TT(cores, grid)


def unsqueeze(tt: TT, keep: tuple[int, ...], grid: Grid) -> TT:
    """Back to all axes of ``grid``: identity cores ``(r, 1, r)`` on the single-node axes."""
    if len(keep) == grid.d:
        return tt.with_grid(grid)
    cores, j, r = [], 0, 1
    for k in range(grid.d):
        if k in keep:
            cores.append(tt.cores[j])
            r = tt.cores[j].shape[2]
            j += 1
        else:
            eye = torch.eye(r, dtype=tt.dtype, device=tt.device)
            cores.append(eye[:, None, :])
    return TT(cores, grid)
