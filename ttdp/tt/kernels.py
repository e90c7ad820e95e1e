"""Row vectors times their own core slices: the shared kernel of TT evaluation and TTGO.

Each of ``B`` row vectors ``v[b]`` multiplies its own (optionally interpolated) core slice
``core[:, i[b], :]``. Gathering ``B`` slices and calling ``bmm`` moves ``B r r'`` numbers and runs
``B`` tiny GEMVs; above a few dozen rows it is about 10x faster (measured on the 2-core CPU, r = 60)
to write the products as a sparse ``(B, n r) @ (n r, r')`` product whose rows hold ``v[b]`` at
the columns of the selected slices (one product per interpolation corner, then a lerp). For
short axes and narrow right ranks one dense GEMM ``(B, r) @ (r, n r')`` followed by a row pick is
faster still: it does ``n`` times the flops, but dense GEMM runs ~10x faster per element than
the sparse product, whose per-entry index work also dominates when ``r'`` is small.

No argument checks (it runs thousands of times per solve): callers validate. Public to the
packages above ``ttdp.tt`` that evaluate cores themselves: TT evaluation
(:mod:`ttdp.tt.evaluate`), TTGO (conditioning, beams, refinement) and the policy runtime.
"""

from __future__ import annotations

import warnings

import torch

from .grid import Axis

__all__ = ["SliceTable", "select_mv", "next_index", "chain_mv"]

# Below this many rows the gather + bmm path has less fixed overhead than building a CSR matrix.
_SPARSE_MIN_ROWS = 32


def _gemm_wins(n: int, r_out: int) -> bool:
    # Per row, measured on the 2-core CPU (r = 9..120): GEMM ~0.07 n r r' ns; sparse ~r (0.5 r' + 5)
    # ns. So GEMM for n r' <= 7 r' + 70: n <= 77 at r' = 1, n <= 24 at r' = 4, n <= 10 at r' = 20.
    return n * r_out <= 7 * r_out + 70


def next_index(axis: Axis, device: torch.device | None = None) -> torch.Tensor | None:
    """Interpolation partner of each node of ``axis``, as :meth:`Axis.locate` pairs them.

    Returns:
        ``(n,)`` long: ``i + 1``, with the last node paired with the first on periodic axes and
        with itself otherwise; ``None`` for a discrete axis (never interpolated).
    """
    n = axis.n
    if axis.is_discrete:
        return None
    nxt = torch.arange(1, n + 1, device=device)
    nxt[-1] = 0 if axis.periodic else n - 1
    return nxt


class SliceTable:
    """A core ``(r, n, r')`` laid out for :func:`select_mv`.

    Attributes:
        perm: ``(n, r, r')`` contiguous slices.
        flat: ``(n r, r')`` view of ``perm`` (rows ``i r .. i r + r - 1`` are slice ``i``).
        nxt: ``(n,)`` long index of the interpolation partner of each slice (``i + 1``, wrapping
            on periodic axes), or ``None`` when the axis is never interpolated.
        wide: ``(r, n r')`` core for the GEMM path, or ``None`` where the sparse path is faster.
        r, n: left rank and number of slices.
    """

    def __init__(self, core: torch.Tensor, nxt: torch.Tensor | None = None) -> None:
        self.perm = core.permute(1, 0, 2).contiguous()
        self.n, self.r = self.perm.shape[0], self.perm.shape[1]
        self.flat = self.perm.reshape(self.n * self.r, self.perm.shape[2])
        self.nxt = nxt
        self._pair: torch.Tensor | None = None
        self._ar = torch.arange(self.r, device=core.device)
        self.wide = core.reshape(self.r, -1) if _gemm_wins(self.n, core.shape[2]) else None

    @property
    def pair(self) -> torch.Tensor:
        """``(n, r, 2 r')``: slices ``i`` and ``nxt[i]`` side by side (small batches only, so
        built on first use)."""
        if self._pair is None:
            self._pair = torch.cat([self.perm, self.perm[self.nxt]], dim=2)
        return self._pair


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
    if table.perm.shape[2] == 1:
        # Last core (r' = 1): each product is a dot with one gathered row, cheapest elementwise.
        rows = table.perm[:, :, 0]
        sl = rows.index_select(0, i0)
        if w is not None:
            sl = torch.lerp(sl, rows.index_select(0, table.nxt[i0]), w.unsqueeze(1))
        return (v * sl).sum(1, keepdim=True)
    if table.wide is not None:
        u = (v @ table.wide).view(b * table.n, -1)
        rows = torch.arange(b, device=v.device) * table.n
        out = u.index_select(0, rows + i0)
        if w is None:
            return out
        return torch.lerp(out, u.index_select(0, rows + table.nxt[i0]), w.unsqueeze(1))
    height = table.flat.shape[0]
    out = _csr_mm(b, i0.unsqueeze(1) * r + table._ar, v, height, table.flat)
    if w is None:
        return out
    # Two products and a lerp of the (B, r') results beat one product with 2 r entries per row
    # (1.0-3x, measured): no concatenation, and no column swaps where periodic axes wrap.
    second = _csr_mm(b, table.nxt[i0].unsqueeze(1) * r + table._ar, v, height, table.flat)
    return torch.lerp(out, second, w.unsqueeze(1))


def chain_mv(
    first: torch.Tensor,
    nxt0: torch.Tensor | None,
    tables: list[SliceTable],
    i0: torch.Tensor,
    w: torch.Tensor,
) -> torch.Tensor:
    """Left vectors through the first ``1 + len(tables)`` cores at (interpolated) indices.

    Args:
        first: ``(n_1, r_1)`` slices of the first core (its left rank is 1).
        nxt0: interpolation partners on the first axis (:func:`next_index`), ``None`` if discrete.
        tables: :class:`SliceTable` of each following core; an axis whose table has no ``nxt``
            is looked up exactly.
        i0, w: ``(B, >= 1 + len(tables))`` long indices and float weights of the partners.

    Returns:
        ``(B, r_k)`` float, the product of the selected (interpolated) slices.
    """
    a0 = i0[:, 0]
    v = first.index_select(0, a0)
    if nxt0 is not None:
        v = torch.lerp(v, first.index_select(0, nxt0[a0]), w[:, :1])
    for j, table in enumerate(tables, start=1):
        v = select_mv(v, table, i0[:, j], None if table.nxt is None else w[:, j])
    return v
