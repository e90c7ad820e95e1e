"""Nested index sets, fibers and pivot search of the tensor cross interpolation behind ``cross``.

State (``d`` sites, bonds ``b = 1..d-1`` between sites ``b-1`` and ``b``):

- left sets ``L[b]`` ``(r_b, b)`` and right sets ``R[b]`` ``(r_b, d-b)`` of multi-indices, nested:
  row ``p`` of ``L[b]`` is ``(L[b-1][lpar[b][p]], lloc[b][p])`` and row ``q`` of ``R[b]`` is
  ``(rloc[b][q], R[b+1][rpar[b][q]])``;
- fibers ``T[k] = f(L[k], :, R[k+1])`` ``(r_k, n_k, r_{k+1})``.

The approximation is ``f ~ T[0] P[1]^-1 T[1] ... P[d-1]^-1 T[d-1]`` with ``P[b] = f(L[b], R[b])``
(the rows of ``T[b-1]`` at ``L[b]``); it interpolates ``f`` on every fiber. Pivots are only ever
appended, so all fibers stay valid and each new pivot at bond ``b`` costs exactly one row and one
column of the two-site matrix ``Pi_b = f(L[b-1], :, :, R[b+1])`` (Oseledets & Tyrtyshnikov 2010;
accumulative TCI of Nunez Fernandez et al., SciPost Phys. 2024). Pivots are found by a block
rook-type search on the residual of ``Pi_b``: a few lines on the cheaper side, the argmax lines
on the other side, then greedy full-pivoting elimination on those.
"""

from __future__ import annotations

import torch

from ._cross_eval import Evaluator
from .maxvol import maxvol

__all__ = ["TCIState"]


def _points(left: torch.Tensor, n: int, right: torch.Tensor) -> torch.Tensor:
    """All ``(left row, i, right row)`` multi-indices: ``(ra * n * rc, d)`` in (a, i, c) order."""
    ra, rc = left.shape[0], right.shape[0]
    dev = left.device
    parts = [
        left[:, None, None, :].expand(ra, n, rc, left.shape[1]),
        torch.arange(n, device=dev)[None, :, None, None].expand(ra, n, rc, 1),
        right[None, None, :, :].expand(ra, n, rc, right.shape[1]),
    ]
    return torch.cat(parts, dim=3).reshape(ra * n * rc, left.shape[1] + 1 + right.shape[1])


def skeleton(a: torch.Tensor, rows: torch.Tensor, rtol: float) -> torch.Tensor:
    """``a @ pinv(a[rows])`` computed stably: ``u @ pinv(u[rows])`` on the numerical range of ``a``.

    Args:
        a: ``(m, r)`` fiber matrix; ``rows``: ``(r,)`` long pivot rows; ``rtol``: relative
            singular-value cut for the numerical rank.

    Returns:
        ``(m, r)``; equals ``a @ inv(a[rows])`` when that submatrix is well conditioned, and is
        the zero matrix when ``a`` is zero.
    """
    u, s, _ = torch.linalg.svd(a, full_matrices=False)
    if s.numel() == 0 or not bool(s[0] > 0):
        return torch.zeros_like(a)
    k = int((s > s[0] * rtol).sum())
    u = u[:, :k]
    return u @ torch.linalg.pinv(u[rows], rtol=rtol)


class TCIState:
    """Index sets and fibers of one cross run (see module docstring).

    Args:
        shape: grid shape; evaluator: cached function; generator: seeded random source;
        rtol: relative singular-value cut used when assembling cores.
    """

    def __init__(
        self,
        shape: tuple[int, ...],
        evaluator: Evaluator,
        generator: torch.Generator,
        rtol: float,
    ) -> None:
        self.shape = shape
        self.d = len(shape)
        self.ev = evaluator
        self.gen = generator
        self.rtol = rtol
        self.device = evaluator.device
        self.dtype = evaluator.dtype
        d, dev = self.d, self.device
        empty = torch.zeros(1, 0, dtype=torch.long, device=dev)
        self.L: list[torch.Tensor] = [empty] + [empty] * d
        self.R: list[torch.Tensor] = [empty] * d + [empty]
        zero = torch.zeros(0, dtype=torch.long, device=dev)
        self.lpar = [zero] * (d + 1)
        self.lloc = [zero] * (d + 1)
        self.rpar = [zero] * (d + 1)
        self.rloc = [zero] * (d + 1)
        self.T: list[torch.Tensor] = []
        self._cores: list[torch.Tensor | None] = [None] * d
        # per bond: start lines for the next visit, as (parent, local) pairs, which stay valid
        # while the sets grow (flat positions would not)
        self.hints: list[tuple[str, torch.Tensor] | None] = [None] * (d + 1)
        self.max_pivot = 0.0  # largest residual at an accepted pivot (reset by the caller)

    # ----- set-up ---------------------------------------------------------------------------
    def set_point(self, x: torch.Tensor) -> None:
        """Rank-1 sets through one multi-index ``x`` ``(d,)`` long."""
        dev = self.device
        for b in range(1, self.d):
            self.L[b] = x[None, :b].clone()
            self.R[b] = x[None, b:].clone()
            self.lpar[b] = torch.zeros(1, dtype=torch.long, device=dev)
            self.rpar[b] = torch.zeros(1, dtype=torch.long, device=dev)
            self.lloc[b] = x[b - 1 : b].clone()
            self.rloc[b] = x[b : b + 1].clone()

    def set_from_tt(self, cores: list[torch.Tensor], max_rank: int) -> None:
        """Nested sets from maxvol on the cores of a TT (left-to-right and right-to-left)."""
        d, shape = self.d, self.shape
        ranks = [1] + [min(c.shape[2], max_rank) for c in cores[:-1]] + [1]
        for b in range(1, d):  # ranks no larger than the unfoldings allow
            ranks[b] = min(ranks[b], ranks[b - 1] * shape[b - 1])
        for b in range(d - 1, 0, -1):
            ranks[b] = min(ranks[b], shape[b] * ranks[b + 1])
        w = torch.ones(1, 1, dtype=cores[0].dtype, device=cores[0].device)
        for k in range(d - 1):
            r, n, rr = cores[k].shape
            m = (w @ cores[k].reshape(r, n * rr)).reshape(-1, rr)
            piv = _select(m, ranks[k + 1])
            a, i = piv // n, piv % n
            self.lpar[k + 1], self.lloc[k + 1] = a, i
            self.L[k + 1] = torch.cat([self.L[k][a], i[:, None]], dim=1)
            w = m[piv]
            w = w / w.abs().max().clamp_min(torch.finfo(w.dtype).tiny)
        w = torch.ones(1, 1, dtype=cores[0].dtype, device=cores[0].device)
        for k in range(d - 1, 0, -1):
            r, n, rr = cores[k].shape
            m = (cores[k].reshape(r * n, rr) @ w).reshape(r, n * w.shape[1]).mT
            piv = _select(m, ranks[k])
            j, c = piv // w.shape[1], piv % w.shape[1]
            self.rloc[k], self.rpar[k] = j, c
            self.R[k] = torch.cat([j[:, None], self.R[k + 1][c]], dim=1)
            w = m[piv].mT
            w = w / w.abs().max().clamp_min(torch.finfo(w.dtype).tiny)

    def evaluate_fibers(self) -> None:
        """Evaluate all fibers ``T[k]`` for the current sets."""
        T = []
        for k in range(self.d):
            pts = _points(self.L[k], self.shape[k], self.R[k + 1])
            T.append(self.ev(pts, distinct=True).reshape(self.L[k].shape[0], self.shape[k], -1))
        self.T = T
        self._cores = [None] * self.d

    # ----- assembly -------------------------------------------------------------------------
    def rank(self, b: int) -> int:
        return self.L[b].shape[0]

    def ranks(self) -> tuple[int, ...]:
        return (1,) + tuple(self.rank(b) for b in range(1, self.d)) + (1,)

    def core(self, k: int) -> torch.Tensor:
        """TT core ``k``: ``T[k] P[k+1]^-1`` (last core: ``T[d-1]``), cached until changed."""
        c = self._cores[k]
        if c is None:
            t = self.T[k]
            if k == self.d - 1:
                c = t
            else:
                r, n, rr = t.shape
                rows = self.lpar[k + 1] * n + self.lloc[k + 1]
                c = skeleton(t.reshape(r * n, rr), rows, self.rtol).reshape(r, n, rr)
            self._cores[k] = c
        return c

    def cores(self) -> list[torch.Tensor]:
        return [self.core(k) for k in range(self.d)]

    # ----- pivot search ---------------------------------------------------------------------
    def _col_idx(self, b: int, j: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return torch.cat([j[:, None], self.R[b + 1][c]], dim=1)

    def _row_idx(self, b: int, a: torch.Tensor, i: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.L[b - 1][a], i[:, None]], dim=1)

    def _cols(self, b: int, j: torch.Tensor, c: torch.Tensor, g: torch.Tensor) -> tuple:
        """Values and residuals of columns ``(j, c)`` of ``Pi_b``: two ``(Mr, m)`` tensors."""
        v = self.ev(_points(self.L[b - 1], self.shape[b - 1], self._col_idx(b, j, c)), True)
        v = v.reshape(-1, j.shape[0])
        tb = self.T[b]
        e = v - g @ tb[:, j, c]
        return v, e

    def _rows(self, b: int, a: torch.Tensor, i: torch.Tensor, g: torch.Tensor) -> tuple:
        """Values and residuals of rows ``(a, i)`` of ``Pi_b``: two ``(m, Mc)`` tensors."""
        v = self.ev(_points(self._row_idx(b, a, i), self.shape[b], self.R[b + 1]), True)
        v = v.reshape(a.shape[0], -1)
        tb = self.T[b]
        e = v - g.reshape(-1, tb.shape[0])[a * self.shape[b - 1] + i] @ tb.reshape(tb.shape[0], -1)
        return v, e

    def _random_lines(self, count: int, size: int, taken: torch.Tensor) -> torch.Tensor:
        """Up to ``count`` distinct random positions in ``[0, size)`` outside ``taken``."""
        dev = self.device
        if size <= 4 * (count + taken.numel()) + 64:  # few free positions: enumerate them
            free = torch.ones(size, dtype=torch.bool, device=dev)
            free[taken] = False
            free = free.nonzero()[:, 0]
            perm = torch.randperm(free.numel(), generator=self.gen, device=dev)
            return free[perm[:count]]
        cand = torch.randint(0, size, (2 * count + 8,), generator=self.gen, device=dev)
        cand = cand[~torch.isin(cand, taken)]
        # first occurrences, in draw order (unique() would sort and bias towards low indices)
        uniq, inv = torch.unique(cand, return_inverse=True)
        first = torch.full((uniq.shape[0],), cand.shape[0], dtype=torch.long, device=dev)
        first.scatter_reduce_(0, inv, torch.arange(cand.shape[0], device=dev), "amin")
        return cand[first.sort().values][:count]

    def _frame(self, b: int) -> tuple:
        nl = self.shape[b - 1]
        rl, rr = self.rank(b - 1), self.rank(b + 1)
        mr, mc = rl * nl, self.shape[b] * rr
        prow = self.lpar[b] * nl + self.lloc[b]  # positions of current pivots in Pi_b
        pcol = self.rloc[b] * rr + self.rpar[b]
        return nl, rr, mr, mc, prow, pcol

    def _cap(self, b: int, block: int, max_rank: int) -> int:
        _, _, mr, mc, _, _ = self._frame(b)
        rb = self.rank(b)
        return min(block, max_rank - rb, mr - rb, mc - rb)

    def visit(self, b: int, block: int, tol: float, max_rank: int) -> int:
        """Add up to ``block`` pivots at bond ``b`` whose residual exceeds ``tol``.

        Explores a few lines of ``Pi_b`` on its cheaper side (the best remaining lines of the
        previous visit, plus random ones), takes the line of largest residual through each on
        the other side, and eliminates on those.

        Returns:
            Number of pivots added.
        """
        cap = self._cap(b, block, max_rank)
        if cap <= 0:
            return 0
        nl, rr, mr, mc, prow, pcol = self._frame(b)
        g = self.core(b - 1).reshape(mr, -1)
        start_cols = mr <= mc
        size, taken = (mc, pcol) if start_cols else (mr, prow)
        hint = self.hints[b]
        start = torch.zeros(0, dtype=torch.long, device=self.device)
        if hint is not None and hint[0] == ("c" if start_cols else "r"):
            start = _pos_from_pairs(hint[1], rr if start_cols else nl)
            start = start[~torch.isin(start, taken)][:cap]
        want = cap + (cap + 1) // 2  # a few more lines than pivots: some argmax lines coincide
        extra = self._random_lines(max(1, want - start.numel()), size, torch.cat([taken, start]))
        start = torch.cat([start, extra])
        if start.numel() == 0:
            return 0
        if start_cols:
            vs, es = self._cols(b, start // rr, start % rr, g)
            es[prow] = 0
            best, other = es.abs().max(dim=0)
        else:
            vs, es = self._rows(b, start // nl, start % nl, g)
            vs = vs.mT
            es[:, pcol] = 0
            best, other = es.abs().max(dim=1)
        other = torch.unique(other[best > tol])
        self.hints[b] = None
        if other.numel() == 0:
            return 0
        side = "r" if start_cols else "c"
        return self.expand(b, side, other, cap, tol, hint=True, known=(start, vs))

    def expand(
        self,
        b: int,
        side: str,
        lines: torch.Tensor,
        cap: int,
        tol: float,
        hint: bool = False,
        known: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> int:
        """Evaluate whole lines of ``Pi_b`` (``side`` ``"r"``: rows at flat positions ``lines``,
        ``"c"``: columns) and add up to ``cap`` pivots among them by full-pivoting elimination
        of the residual (each pivot needs one more line on the other side).

        Args:
            known: optional lines on the other side already evaluated, ``(positions (m,),
                values (M, m))``, reused instead of asking the cache again.

        Returns:
            Number of pivots added.
        """
        nl, rr, mr, mc, prow, pcol = self._frame(b)
        g = self.core(b - 1).reshape(mr, -1)
        if side == "r":
            vo, eo = self._rows(b, lines // nl, lines % nl, g)  # (p, mc)
            eo[:, pcol] = 0
        else:
            vo, eo = self._cols(b, lines // rr, lines % rr, g)  # (mr, p)
            eo = eo.mT.clone()
            eo[:, prow] = 0
        top = float(eo.abs().max()) if eo.numel() else 0.0
        sel_o, sel_s = _greedy_pivots(eo, cap, tol)
        if sel_o.numel() == 0:
            return 0
        self.max_pivot = max(self.max_pivot, top)
        lines_o = lines[sel_o]
        vs = None
        if known is not None:  # reuse explored lines when all chosen ones are among them
            eq = sel_s[:, None] == known[0][None, :]
            if bool(eq.any(dim=1).all()):
                vs = known[1][:, eq.to(torch.uint8).argmax(dim=1)]
        if side == "r":
            a, i = lines_o // nl, lines_o % nl
            j, c = sel_s // rr, sel_s % rr
            vcol = self._cols(b, j, c, g)[0] if vs is None else vs
            vrow = vo[sel_o]
        else:
            j, c = lines_o // rr, lines_o % rr
            a, i = sel_s // nl, sel_s % nl
            vrow = self._rows(b, a, i, g)[0] if vs is None else vs.mT
            vcol = vo.reshape(mr, -1)[:, sel_o]
        if hint:  # the best remaining lines of the elimination start the next visit
            rest = eo.abs().max(dim=0).values
            nxt = rest.argsort(descending=True)[: max(cap, 1)]
            nxt = nxt[rest[nxt] > tol]
            if nxt.numel():
                base = rr if side == "r" else nl
                other_side = "c" if side == "r" else "r"
                self.hints[b] = (other_side, torch.stack([nxt // base, nxt % base], 1))
        self._commit(b, a, i, j, c, vrow, vcol)
        return int(a.numel())

    def add_points(self, x: torch.Tensor, tol: float, max_rank: int) -> int:
        """Global pivots: follow multi-indices ``x`` ``(q, d)`` through the bonds, left to right.

        At bond ``b`` each point has a representative prefix in ``L[b-1]`` (its own prefix where
        that is a pivot); the row (representative, ``x[b-1]``) of ``Pi_b`` becomes a pivot with
        its best column if its residual exceeds ``tol``. Otherwise that row is already well
        interpolated and the pivot with the largest interpolation coefficient in it represents
        the point at the next bond. This reaches error that the local searches miss (sparse
        residuals such as kinks), at one row and one column per pivot.

        Returns:
            Number of pivots added.
        """
        added = 0
        rep = torch.zeros(x.shape[0], dtype=torch.long, device=self.device)
        for b in range(1, self.d):
            nl = self.shape[b - 1]
            rows = rep * nl + x[:, b - 1]
            prow = self.lpar[b] * nl + self.lloc[b]
            new = torch.unique(rows[~torch.isin(rows, prow)])
            cap = self._cap(b, new.numel(), max_rank)
            if cap > 0:
                added += self.expand(b, "r", new, cap, tol)
                prow = self.lpar[b] * nl + self.lloc[b]
            # representative in L[b]: the pivot itself, else the dominant coefficient
            is_piv = rows[:, None] == prow[None, :]
            hit, pos = is_piv.max(dim=1)
            g = self.core(b - 1).reshape(-1, self.rank(b))
            rep = torch.where(hit, pos, g[rows].abs().argmax(dim=1))
        return added

    def _commit(self, b, a, i, j, c, vrow, vcol) -> None:
        nl, nr = self.shape[b - 1], self.shape[b]
        rl, rr = self.rank(b - 1), self.rank(b + 1)
        self.L[b] = torch.cat([self.L[b], self._row_idx(b, a, i)])
        self.lpar[b] = torch.cat([self.lpar[b], a])
        self.lloc[b] = torch.cat([self.lloc[b], i])
        self.R[b] = torch.cat([self.R[b], self._col_idx(b, j, c)])
        self.rloc[b] = torch.cat([self.rloc[b], j])
        self.rpar[b] = torch.cat([self.rpar[b], c])
        p = a.shape[0]
        self.T[b - 1] = torch.cat([self.T[b - 1], vcol.reshape(rl, nl, p)], dim=2)
        self.T[b] = torch.cat([self.T[b], vrow.reshape(p, nr, rr)], dim=0)
        self._cores[b - 1] = None
        self._cores[b] = None


def _pos_from_pairs(pairs: torch.Tensor, base: int) -> torch.Tensor:
    return pairs[:, 0] * base + pairs[:, 1]


def _greedy_pivots(e: torch.Tensor, cap: int, tol: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Full-pivoting elimination on ``e`` ``(p, M)``: up to ``cap`` pivots with ``|e| > tol``.

    Returns:
        ``(rows into e, columns into e)``, long. ``e`` is overwritten with the residual.
    """
    rows, cols = [], []
    m = e.shape[1]
    for _ in range(min(cap, e.shape[0])):
        val, flat = e.abs().reshape(-1).max(dim=0)
        if not bool(val > tol):
            break
        p, q = int(flat) // m, int(flat) % m
        rows.append(p)
        cols.append(q)
        e -= e[:, q : q + 1] * (e[p : p + 1, :] / e[p, q])
        e[p, :] = 0
        e[:, q] = 0
    dev = e.device
    return (
        torch.tensor(rows, dtype=torch.long, device=dev),
        torch.tensor(cols, dtype=torch.long, device=dev),
    )


def _select(m: torch.Tensor, r: int) -> torch.Tensor:
    """``r`` maximum-volume rows of ``m`` ``(rows, cols)``, on its dominant ``r``-dim range."""
    if r < m.shape[1]:
        u, _, _ = torch.linalg.svd(m, full_matrices=False)
        m = u[:, :r]
    piv, _ = maxvol(m)
    return piv
