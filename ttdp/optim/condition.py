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
from ..tt.grid import Axis, Grid, OutOfRange
from ..tt.tensor import TT
from ._kernels import SliceTable, select_mv
from .errors import TTGOError

__all__ = ["Conditioned", "GivenPlan", "condition"]

# Elements of the temporary per-chunk tensors (about 64 MB in float64).
_BUDGET = 2**23


class Conditioned(NamedTuple):
    """A batch of TTs over the remaining axes.

    Attributes:
        left: ``(N, r_k)`` left vectors, dtype and device of the TT.
        cores: the ``d - k`` remaining cores (shared by the batch, not copied), the first of
            shape ``(r_k, n, r)``: ``F(x_i, y) = left[i] @ cores[0][:, y_1] @ ... @ cores[-1][:, y_m]``.
        grid: the grid of the remaining axes (``tt.grid[k:]``), or ``None``.
    """

    left: torch.Tensor
    cores: list[torch.Tensor]
    grid: Grid | None


def _next_index(axis: Axis, device: torch.device) -> torch.Tensor | None:
    n = axis.n
    if axis.is_discrete:
        return None
    nxt = torch.arange(1, n + 1, device=device)
    nxt[-1] = 0 if axis.periodic else n - 1
    return nxt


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
        self.tables: list[SliceTable | None] = []
        for j, ax in enumerate(axes):
            nxt = _next_index(ax, self.device)
            if j == 0:
                self.first = tt.cores[0][0]  # (n, r1)
                self.tables.append(None)
            else:
                self.tables.append(SliceTable(tt.cores[j], nxt))
        self._uni = [j for j, a in enumerate(axes) if not a.is_discrete and a.is_uniform]
        self._other = [j for j in range(k) if j not in self._uni]
        if self._uni:
            dev, dt = self.device, self.dtype
            ua = [axes[j] for j in self._uni]
            inf = float("inf")
            lo = [a.nodes[0] for a in ua]
            self._lo = torch.tensor(lo, device=dev, dtype=dt)
            self._cmin = torch.tensor([-inf if a.periodic else a.lo for a in ua], device=dev, dtype=dt)
            self._cmax = torch.tensor([inf if a.periodic else a.hi for a in ua], device=dev, dtype=dt)
            h = [a.period / a.n if a.periodic else (a.hi - a.lo) / (a.n - 1) for a in ua]
            self._h = torch.tensor(h, device=dev, dtype=dt)
            self._n = torch.tensor([a.n for a in ua], device=dev, dtype=dt)
            self._nl = self._n.long()
            self._imax = torch.tensor([a.n - 1 if a.periodic else a.n - 2 for a in ua], device=dev)
            self._any_periodic = any(a.periodic for a in ua)
            self._all_uni = len(self._uni) == k
            self._uni_t = torch.tensor(self._uni, device=dev)

    def chunk(self) -> int:
        """Most states whose conditioning temporaries fit the element budget."""
        widest = max([2 * self.r_out] + [2 * (t.r + 1) for t in self.tables if t is not None])
        return max(1, _BUDGET // widest)

    def locate(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``x``: ``(N, k)`` float -> ``(i0, i1, w)`` each ``(N, k)`` (long, long, float)."""
        n = x.shape[0]
        if self._uni and self._all_uni:
            return self._locate_uniform(x)
        i0 = torch.empty(n, self.k, dtype=torch.long, device=x.device)
        i1 = torch.empty_like(i0)
        w = torch.empty(n, self.k, dtype=x.dtype, device=x.device)
        if self._uni:
            a, b, c = self._locate_uniform(x.index_select(1, self._uni_t))
            i0[:, self._uni], i1[:, self._uni], w[:, self._uni] = a, b, c
        for j in self._other:
            try:
                a, b, c = self.axes[j].locate(x[:, j], self.out_of_range)
            except ValueError as e:
                raise TTGOError(f"argument 'given': column {j}: {e}") from None
            i0[:, j], i1[:, j], w[:, j] = a, b, c
        return i0, i1, w

    def _locate_uniform(self, x: torch.Tensor):
        if self.out_of_range == "raise":
            span = self._cmax - self._cmin
            bad = (x < self._cmin - 1e-12 * span) | (x > self._cmax + 1e-12 * span)
            if bool(bad.any()):
                row, col = (int(t) for t in bad.nonzero()[0])
                j = self._uni[col] if not self._all_uni else col
                raise TTGOError(
                    f"argument 'given': value {x[row, col].item()} in row {row}, column {j} is "
                    f"outside the grid range [{self.axes[j].lo}, {self.axes[j].hi}]"
                )
        u = (torch.clamp(x, self._cmin, self._cmax) - self._lo) / self._h
        if self._any_periodic:
            u = torch.remainder(u, self._n)  # a no-op on clamped non-periodic columns
        i0 = torch.minimum(torch.floor(u).long().clamp_(min=0), self._imax)
        w = (u - i0).clamp_(0.0, 1.0)
        i1 = torch.remainder(i0 + 1, self._nl) if self._any_periodic else i0 + 1
        return i0, i1, w

    def left(self, x: torch.Tensor) -> torch.Tensor:
        """Left vectors for states ``x``: ``(N, k)`` float (finite, validated) -> ``(N, r_k)``."""
        n = x.shape[0]
        if self.k == 0:
            return torch.ones(n, 1, device=self.device, dtype=self.dtype)
        i0, i1, w = self.locate(x)
        for j in range(self.k):
            a0 = i0[:, j]
            if j == 0:
                v = self.first[a0]
                if not self.axes[0].is_discrete:
                    v = torch.lerp(v, self.first[i1[:, 0]], w[:, :1])
            elif self.axes[j].is_discrete:
                v = select_mv(v, self.tables[j], a0)
            else:
                v = select_mv(v, self.tables[j], a0, i1[:, j], w[:, j])
        return v


def check_given(given: object, k: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """Validate ``given`` as ``(N, k)`` finite floats and move it to ``dtype``/``device``."""
    if not isinstance(given, torch.Tensor):
        raise TTGOError(f"argument 'given': expected a (N, {k}) float tensor, got {type(given).__name__}")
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
            f"argument 'given': non-finite value {given[row, col].item()} at row {row}, column {col}"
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
    left = torch.cat([plan.left(x[s : s + step]) for s in range(0, x.shape[0], step)]) if len(x) else (
        torch.empty(0, tt.ranks[k], dtype=tt.dtype, device=tt.device)
    )
    return Conditioned(left, list(tt.cores[k:]), tt.grid[k:] if tt.grid is not None else None)
