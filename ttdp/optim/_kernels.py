"""Row vectors times their own core slices: the kernel shared by conditioning, beams, refinement.

Each of ``B`` row vectors ``v[b]`` multiplies its own (optionally interpolated) core slice
``core[:, i[b], :]``. Gathering ``B`` slices and calling ``bmm`` moves ``B r r'`` numbers and runs
``B`` tiny GEMVs; above a few dozen rows it is about 10x faster (measured on the 2-core CPU, r = 60)
to write the products as one sparse ``(B, n r) @ (n r, r')`` product whose rows hold ``v[b]``
(scaled by the interpolation weights) at the columns of the selected slices.
"""

from __future__ import annotations

import warnings

import torch

__all__ = ["SliceTable", "select_mv"]

# Below this many rows the gather + bmm path has less fixed overhead than building a CSR matrix.
_SPARSE_MIN_ROWS = 32


class SliceTable:
    """A core ``(r, n, r')`` laid out for :func:`select_mv`.

    Attributes:
        perm: ``(n, r, r')`` contiguous slices.
        flat: ``(n r, r')`` view of ``perm`` (rows ``i r .. i r + r - 1`` are slice ``i``).
        nxt: ``(n,)`` long index of the interpolation partner of each slice (``i + 1``, wrapping
            on periodic axes), or ``None`` when the axis is never interpolated.
        pair: ``(n, r, 2 r')`` slices ``i`` and ``nxt[i]`` side by side, or ``None``.
        r, n: left rank and number of slices.
    """

    def __init__(self, core: torch.Tensor, nxt: torch.Tensor | None = None) -> None:
        self.perm = core.permute(1, 0, 2).contiguous()
        self.n, self.r = self.perm.shape[0], self.perm.shape[1]
        self.flat = self.perm.reshape(self.n * self.r, self.perm.shape[2])
        self.nxt = nxt
        self.pair = None if nxt is None else torch.cat([self.perm, self.perm[nxt]], dim=2)
        # Periodic axes wrap (nxt[n-1] = 0); CSR rows then need their two column blocks swapped
        # to keep column indices sorted, which some sparse backends require.
        self.wraps = nxt is not None and bool((nxt < torch.arange(self.n, device=nxt.device)).any())
        self._ar = torch.arange(self.r, device=core.device)


def _csr_mm(
    rows: int, cols: torch.Tensor, vals: torch.Tensor, width: int, dense: torch.Tensor
) -> torch.Tensor:
    nnz = cols.shape[1]
    crow = torch.arange(0, rows * nnz + 1, nnz, device=dense.device)
    with warnings.catch_warnings():
        # torch flags sparse CSR as beta on first use; the product used here is long stable.
        warnings.simplefilter("ignore", UserWarning)
        s = torch.sparse_csr_tensor(
            crow, cols.reshape(-1), vals.reshape(-1), size=(rows, width), check_invariants=False
        )
        return s @ dense


def select_mv(
    v: torch.Tensor,
    table: SliceTable,
    i0: torch.Tensor,
    w: torch.Tensor | None = None,
) -> torch.Tensor:
    """``out[b] = v[b] @ ((1 - w[b]) core[:, i0[b]] + w[b] core[:, nxt[i0[b]]])``.

    Args:
        v: ``(B, r)`` float.
        table: the core's :class:`SliceTable` (built with ``nxt`` when ``w`` is given).
        i0: ``(B,)`` long slice index.
        w: ``(B,)`` float weight of the partner slice ``nxt[i0]``; ``None`` for no
            interpolation.

    Returns:
        ``(B, r')`` float, dtype and device of ``v``.
    """
    b, r = v.shape
    if b < _SPARSE_MIN_ROWS:
        if w is None:
            return torch.bmm(v.unsqueeze(1), table.perm.index_select(0, i0)).squeeze(1)
        out = torch.bmm(v.unsqueeze(1), table.pair.index_select(0, i0)).squeeze(1)
        half = out.shape[1] // 2
        return torch.lerp(out[:, :half], out[:, half:], w.unsqueeze(1))
    base = i0.unsqueeze(1) * r + table._ar
    if w is None:
        return _csr_mm(b, base, v, table.flat.shape[0], table.flat)
    i1 = table.nxt[i0]
    w1 = w.unsqueeze(1)
    a, c = v - v * w1, v * w1
    second = i1.unsqueeze(1) * r + table._ar
    if table.wraps:
        swap = (i1 < i0).unsqueeze(1)
        base, second = torch.where(swap, second, base), torch.where(swap, base, second)
        a, c = torch.where(swap, c, a), torch.where(swap, a, c)
    cols = torch.cat([base, second], dim=1)
    vals = torch.cat([a, c], dim=1)
    return _csr_mm(b, cols, vals, table.flat.shape[0], table.flat)
