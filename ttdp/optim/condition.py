"""Conditioning: fix the first k axes of a TT at points and contract them into left vectors.

For a TT ``F(x, y)`` whose first ``k`` axes are ``x``, ``F(x, .) = l(x) @ G_{k+1} ... G_d`` with
``l(x) = G_1(x_1) ... G_k(x_k)`` a ``(r_k,)`` row vector, each ``G_j(x_j)`` interpolated exactly as
:func:`ttdp.tt.eval_points` does (linear on continuous axes, wrap on periodic ones, exact on
discrete ones). A batch of states therefore becomes a batch of TTs over ``y`` that share their
cores and differ only in the left vector.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from ..tt.evaluate import DEFAULT_MAX_BATCH
from ..tt.grid import Grid, OutOfRange
from ..tt.kernels import SliceTable, chain_mv, next_index
from ..tt.tensor import TT
from .errors import TTGOError

__all__ = ["Conditioned", "GivenPlan", "condition"]

# Elements of the temporary per-chunk tensors (about 64 MB in float64).
_BUDGET = 2**23
# Up to this many states, conditioning gathers all slices at once (fewer, larger ops).
_STACK_MAX_ROWS = 8


class Conditioned(NamedTuple):
    """A batch of TTs over the remaining axes.

    Attributes:
        left: ``(N, r_k)`` left vectors, dtype and device of the TT.
        cores: the ``d - k`` remaining cores (shared by the batch, not copied), the first of
            shape ``(r_k, n, r)``:
            ``F(x_i, y) = left[i] @ cores[0][:, y_1] @ ... @ cores[-1][:, y_m]``.
        grid: the grid of the remaining axes (``tt.grid[k:]``), or ``None``.
    """

    left: torch.Tensor
    cores: list[torch.Tensor]
    grid: Grid | None


class GivenPlan:
    """Precomputed tables for conditioning one TT on its first ``k`` axes (reused across calls).

    Uniformly spaced continuous axes (periodic or not) are located together with a handful of
    vectorized ops, which keeps single-state latency low; other axes fall back to
    :meth:`ttdp.tt.Axis.locate`. Both reproduce ``Axis.locate`` (tests compare them).
    """

    def __init__(self, tt: TT, k: int, out_of_range: OutOfRange = "clamp") -> None:
        if tt.grid is None and k > 0:
            raise TTGOError("argument 'tt': conditioning on points needs a TT with a grid")
        if out_of_range not in ("clamp", "raise"):
            raise TTGOError(
                f"argument 'out_of_range': expected 'clamp' or 'raise', got {out_of_range!r}"
            )
        self.k = k
        self.device, self.dtype = tt.device, tt.dtype
        self.r_out = tt.ranks[k]
        self.out_of_range = out_of_range
        axes = tt.grid.axes[:k] if k > 0 else ()
        self.axes = axes
        self.first = None
        self._stack = None
        self.tables: list[SliceTable | None] = []
        for j, ax in enumerate(axes):
            nxt = next_index(ax, self.device)
            if j == 0:
                self.first = tt.cores[0][0]  # (n, r1)
                self.tables.append(None)
            else:
                self.tables.append(SliceTable(tt.cores[j], nxt))
        dev, dt = self.device, self.dtype
        self._nxt0 = next_index(axes[0], dev) if k else None
        kinds = ["d" if a.is_discrete else "u" if a.is_uniform else "o" for a in axes]
        self._disc = [j for j in range(k) if kinds[j] == "d"]
        self._other = [j for j in range(k) if kinds[j] == "o"]
        self._disc_t = torch.tensor(self._disc, device=dev, dtype=torch.long)
        inf = float("inf")
        # Uniform continuous columns follow Axis.locate's formula; discrete and non-uniform
        # columns get neutral parameters here (u = 0) and are overwritten below.
        lo, h, cmin, cmax, nn, imax, chk_lo, chk_hi = [], [], [], [], [], [], [], []
        for a, kind in zip(axes, kinds, strict=True):
            if kind != "u":
                lo.append(0.0), h.append(1.0), cmin.append(0.0), cmax.append(0.0)
                nn.append(1), imax.append(0), chk_lo.append(-inf), chk_hi.append(inf)
            elif a.periodic:
                lo.append(a.nodes[0]), h.append(a.period / a.n), cmin.append(-inf)
                cmax.append(inf), nn.append(a.n), imax.append(a.n - 1)
                chk_lo.append(-inf), chk_hi.append(inf)
            else:
                lo.append(a.lo), h.append((a.hi - a.lo) / (a.n - 1)), cmin.append(a.lo)
                cmax.append(a.hi), nn.append(a.n), imax.append(a.n - 2)
                span = 1e-12 * (a.hi - a.lo)
                chk_lo.append(a.lo - span), chk_hi.append(a.hi + span)

        def tens(vals, dtype=dt):
            return torch.tensor(vals, device=dev, dtype=dtype)

        self._lo, self._h, self._cmin, self._cmax = tens(lo), tens(h), tens(cmin), tens(cmax)
        self._n = tens(nn)
        self._imax = tens(imax, torch.long)
        self._chk_lo, self._chk_hi = tens(chk_lo), tens(chk_hi)
        self._any_periodic = any(a.periodic for a in axes)
        if self._disc:
            width = max(axes[j].n for j in self._disc)
            pad = [list(axes[j].nodes) + [inf] * (width - axes[j].n) for j in self._disc]
            self._dnodes = tens(pad)  # (kd, width), padding never nearest
            tol = [1e-6 * max(1.0, max(abs(v) for v in axes[j].nodes)) for j in self._disc]
            self._dtol = tens(tol)

    def chunk(self) -> int:
        """Most states whose conditioning temporaries fit the element budget."""
        widest = max([2 * self.r_out] + [4 * (t.r + 1) for t in self.tables if t is not None])
        return max(1, _BUDGET // widest)

    def locate(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Interpolation cells of states, as :meth:`ttdp.tt.Grid.locate`.

        Args:
            x: ``(N, k)`` float, finite.

        Returns:
            ``(i0, w)``: ``(N, k)`` long left node and ``(N, k)`` float weight of its partner
            node (``i0 + 1``, wrapping on periodic axes; ``w = 0`` on discrete axes).
        """
        if self.out_of_range == "raise":
            bad = (x < self._chk_lo) | (x > self._chk_hi)
            if bool(bad.any()):
                row, col = (int(t) for t in bad.nonzero()[0])
                a = self.axes[col]
                raise TTGOError(
                    f"argument 'given': value {x[row, col].item()} in row {row}, column {col} is "
                    f"outside the grid range [{a.lo}, {a.hi}]"
                )
        u = (torch.clamp(x, self._cmin, self._cmax) - self._lo) / self._h
        if self._any_periodic:
            u = torch.remainder(u, self._n)  # a no-op on clamped non-periodic columns
        i0 = torch.minimum(torch.floor(u).long().clamp_(min=0), self._imax)
        w = (u - i0).clamp_(0.0, 1.0)
        if self._disc:
            dist = (x.index_select(1, self._disc_t).unsqueeze(2) - self._dnodes).abs()
            dmin, di = dist.min(dim=2)
            if self.out_of_range == "raise" and bool((dmin > self._dtol).any()):
                row, c = (int(t) for t in (dmin > self._dtol).nonzero()[0])
                j = self._disc[c]
                raise TTGOError(
                    f"argument 'given': value {x[row, j].item()} in row {row}, column {j} is not "
                    f"one of the discrete choices {self.axes[j].nodes}"
                )
            i0 = i0.index_copy(1, self._disc_t, di)
        for j in self._other:
            try:
                a, _, c = self.axes[j].locate(x[:, j], self.out_of_range)
            except ValueError as e:
                raise TTGOError(f"argument 'given': column {j}: {e}") from None
            i0[:, j], w[:, j] = a, c
        return i0, w

    def _stacked(self):
        """Pair slices of axes 1..k-1, zero-padded to the largest rank and stacked:
        ``(sum n_j, R, 2 R)`` plus each axis's row offset (built on first use)."""
        if self._stack is None:
            rmax = max(t.r for t in self.tables[1:])
            rmax = max(rmax, max(t.perm.shape[2] for t in self.tables[1:]))
            blocks = []
            for t in self.tables[1:]:
                n, r, r1 = t.perm.shape
                nxt = t.nxt if t.nxt is not None else torch.arange(n, device=self.device)
                z = torch.zeros(n, rmax, 2 * rmax, dtype=self.dtype, device=self.device)
                z[:, :r, :r1] = t.perm
                z[:, :r, rmax : rmax + r1] = t.perm[nxt]
                blocks.append(z)
            sizes = [t.n for t in self.tables[1:]]
            offsets = torch.tensor([0, *sizes[:-1]], device=self.device).cumsum(0)
            self._stack = (torch.cat(blocks), offsets, rmax)
        return self._stack

    def left(self, x: torch.Tensor) -> torch.Tensor:
        """Left vectors for states ``x``: ``(N, k)`` float (finite, validated) -> ``(N, r_k)``."""
        n = x.shape[0]
        if self.k == 0:
            return torch.ones(n, 1, device=self.device, dtype=self.dtype)
        i0, w = self.locate(x)
        if self.k == 1 or n > _STACK_MAX_ROWS:
            return chain_mv(self.first, self._nxt0, self.tables[1:], i0, w)
        # Few states: per-op overhead dominates, so gather and interpolate the slices of all
        # axes at once (discrete axes have w = 0) and chain k - 1 small matmuls.
        v = chain_mv(self.first, self._nxt0, [], i0, w)  # the first core only
        stack, offsets, rmax = self._stacked()
        pairs = stack[i0[:, 1:] + offsets]  # (n, k-1, R, 2R)
        sl = torch.lerp(pairs[..., :rmax], pairs[..., rmax:], w[:, 1:, None, None])
        out = torch.nn.functional.pad(v, (0, rmax - v.shape[1])).unsqueeze(1)
        for j in range(self.k - 1):
            out = torch.bmm(out, sl[:, j])
        return out[:, 0, : self.r_out]


def check_given(given: object, k: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """Validate ``given`` as ``(N, k)`` finite floats and move it to ``dtype``/``device``."""
    if not isinstance(given, torch.Tensor):
        raise TTGOError(
            f"argument 'given': expected a (N, {k}) float tensor, got {type(given).__name__}"
        )
    if given.ndim != 2 or given.shape[1] != k:
        raise TTGOError(
            f"argument 'given': expected shape (N, {k}) (one column per conditioned axis), "
            f"got {tuple(given.shape)}"
        )
    if not given.is_floating_point():
        raise TTGOError(f"argument 'given': expected a floating tensor, got dtype {given.dtype}")
    if given.numel() and not bool(torch.isfinite(given).all()):
        row, col = (int(t) for t in (~torch.isfinite(given)).nonzero()[0])
        raise TTGOError(
            f"argument 'given': non-finite value {given[row, col].item()} at row {row}, "
            f"column {col}"
        )
    return given.to(device=device, dtype=dtype)


def condition(
    tt: TT,
    given: torch.Tensor,
    *,
    out_of_range: OutOfRange = "clamp",
    max_batch: int = DEFAULT_MAX_BATCH,
) -> Conditioned:
    """Contract the first ``k = given.shape[1]`` axes of ``tt`` at the points ``given``.

    Args:
        tt: TT with a grid, ``d > k`` axes.
        given: ``(N, k)`` float points of the first ``k`` axes in grid units (discrete axes carry
            their values); finite.
        out_of_range: ``"clamp"`` (constant extrapolation, as :func:`ttdp.tt.eval_points`) or
            ``"raise"``.
        max_batch: most states contracted at once (memory bound).

    Returns:
        :class:`Conditioned`: ``left`` ``(N, r_k)`` (dtype/device of ``tt``), the remaining
        cores and their grid.
    """
    if not isinstance(tt, TT):
        raise TTGOError(f"argument 'tt': expected a TT, got {type(tt).__name__}")
    k = given.shape[1] if isinstance(given, torch.Tensor) and given.ndim == 2 else -1
    if not 0 <= k < tt.d:
        raise TTGOError(
            f"argument 'given': expected shape (N, k) with 0 <= k < d = {tt.d}, got "
            f"{tuple(given.shape) if isinstance(given, torch.Tensor) else type(given).__name__}"
        )
    if isinstance(max_batch, bool) or not isinstance(max_batch, int) or max_batch < 1:
        raise TTGOError(f"argument 'max_batch': expected an int >= 1, got {max_batch!r}")
    x = check_given(given, k, tt.dtype, tt.device)
    plan = GivenPlan(tt, k, out_of_range)
    step = min(max_batch, plan.chunk())
    if len(x):
        left = torch.cat([plan.left(x[s : s + step]) for s in range(0, x.shape[0], step)])
    else:
        left = torch.empty(0, tt.ranks[k], dtype=tt.dtype, device=tt.device)
    return Conditioned(left, list(tt.cores[k:]), tt.grid[k:] if tt.grid is not None else None)
