"""Held-out error of a TT-Cross run: the validation set, and the fresh-point check behind
``CONVERGED``.

The validation set steers the run (when to stop sweeping, which slices need pivots), so it is
not an unbiased judge of the result: a sweep that fixes the few points where the set saw error
drives its estimate to zero while error elsewhere stays. The check therefore draws points that
took no part in any decision, and a run counts as converged only if the error there is small
with a stated statistical margin (see :func:`error_bound`).
"""

from __future__ import annotations

import math

import torch

from .evaluate import eval_indices
from .tensor import TT

__all__ = ["stratified_indices", "Validation", "error_bound", "carriers", "is_sparse", "Z_CHECK"]

# One-sided normal quantile of the check: the squared error bound is the estimate plus this many
# standard errors (2.0: about 97.7 % confidence under the normal approximation).
Z_CHECK = 2.0

# Error counts as sparse where at most this share of the sample, or _FEW points, carries it
# (an estimate resting on k points has a relative standard error of about 1 / sqrt(k)); such
# error is what the local searches and small samples miss.
_SPARSE = 0.02
_FEW = 10


def carriers(diff: torch.Tensor) -> float:
    """``(sum e^2)^2 / sum e^4`` of the errors ``diff`` ``(m,)``: the number of points the error
    is spread over (``m`` for equal errors everywhere, ``k`` for ``k`` equal errors and zeros
    elsewhere; ``0`` for no error)."""
    sq = diff * diff
    s2 = float(sq.sum())
    return s2 * s2 / float((sq * sq).sum()) if s2 > 0.0 else 0.0


def is_sparse(n_carriers: float, n: int) -> bool:
    """Whether error spread over ``n_carriers`` of ``n`` sample points counts as sparse."""
    return n_carriers <= max(_FEW, _SPARSE * n)


def stratified_indices(shape: tuple[int, ...], n: int, gen: torch.Generator) -> torch.Tensor:
    """``n`` random multi-indices ``(n, d)`` long that cover every node of every axis about
    equally often (a Latin hypercube on the grid): column ``k`` is a random permutation of the
    nodes ``0..n_k-1`` repeated ``ceil(n / n_k)`` times. Each point is still uniform on the grid,
    so a mean over the set estimates the mean over the grid, and each one-node slice of an axis
    holds at least ``n // n_k`` points."""
    dev = gen.device
    cols = []
    for nk in shape:
        reps = -(-n // nk)
        base = torch.arange(nk, device=dev).repeat(reps)
        # random offset, so the truncated tail does not always favour the low nodes
        base = (base + int(torch.randint(0, nk, (1,), generator=gen, device=dev))) % nk
        cols.append(base[torch.randperm(base.numel(), generator=gen, device=dev)[:n]])
    return torch.stack(cols, 1)


def error_bound(
    diff: torch.Tensor, y: torch.Tensor, z: float = Z_CHECK, scale: float = 0.0
) -> tuple[float, float]:
    """Relative error ``||diff|| / ||y||`` on a uniform sample and an upper confidence bound.

    The squared relative error is a ratio of means, ``R = mean(diff^2) / mean(y^2)``; its
    standard error by the delta method is ``sqrt(var(diff^2 - R y^2) / m) / mean(y^2)``. The
    bound is ``sqrt(R + z * se)``. Error carried by few sample points (sparse error) makes the
    standard error large, so a sample that barely saw the error does not pass by luck. Error on
    a part of the grid that holds no sample point is not seen by any such bound: a sample of
    ``m`` uniform points misses a part holding a share ``p`` of the grid with probability
    ``(1 - p)^m``, under 5 % for ``p >= 3 / m``.

    Args:
        diff: ``(m,)`` prediction minus ``f`` at the sample points; y: ``(m,)`` ``f`` there.
        z: standard errors added; scale: magnitude of ``f`` used as its RMS where ``y`` is all
            zero on the sample.

    Returns:
        ``(estimate, bound)``; ``(inf, inf)`` if ``y`` and ``scale`` are zero and ``diff``
        is not.
    """
    m = y.numel()
    u, v = diff * diff, y * y
    sv = float(v.sum())
    if sv == 0.0:
        if scale > 0.0:
            v = torch.full_like(v, scale * scale)
            sv = float(v.sum())
        elif float(u.sum()) == 0.0:
            return 0.0, 0.0
        else:
            return math.inf, math.inf
    r = float(u.sum()) / sv
    w = u - r * v
    se = float(torch.linalg.vector_norm(w)) * math.sqrt(m / max(m - 1, 1)) / sv
    return math.sqrt(r), math.sqrt(r + z * se)


class Validation:
    """Held-out points, the values of f there, and the error of a TT on them: relative over the
    whole set, and per one-node slice of each axis (the worst slice's RMS error relative to the
    RMS of f over the whole set).

    Args:
        idx: ``(N, d)`` long multi-indices; y: ``(N,)`` values of f there; max_batch: chunk of
            TT evaluations; shape: grid shape.
    """

    def __init__(
        self, idx: torch.Tensor, y: torch.Tensor, max_batch: int, shape: tuple[int, ...]
    ) -> None:
        self.idx, self.y = idx, y
        self.keep = torch.ones(y.shape[0], dtype=torch.bool, device=y.device)
        self.max_batch = max_batch
        self.scale = 0.0  # fallback denominator when f vanishes on the set
        offsets = torch.tensor([0, *shape[:-1]], device=idx.device).cumsum(0)
        self.sid = idx + offsets  # (N, d) flat slice id of each point on each axis
        self.n_slices = int(sum(shape))
        self.offsets = offsets
        self.slice_error = math.inf
        self.per_slice = torch.zeros(0, dtype=y.dtype, device=y.device)
        self.abs_err = torch.zeros(0, dtype=y.dtype, device=y.device)  # |pred - y|, last error()
        self.carriers = math.inf  # points that carry the last error (participation ratio)
        # points drawn uniformly (the Latin hypercube), not added for their error by extend()
        self.uniform = torch.ones(y.shape[0], dtype=torch.bool, device=y.device)
        self.uniform_error = math.inf  # relative error over the kept uniform points

    @property
    def size(self) -> int:
        return int(self.keep.sum())

    def exclude(self, x: torch.Tensor) -> None:
        """Drop points equal to a multi-index of ``x`` ``(d,)`` or ``(q, d)`` (they became
        pivots, so they are not held out any more)."""
        x = x.reshape(-1, self.idx.shape[1])
        self.keep &= ~(self.idx[:, None, :] == x[None]).all(dim=2).any(dim=1)

    def extend(self, idx: torch.Tensor, y: torch.Tensor) -> None:
        """Add held-out points ``idx`` ``(m, d)`` with values ``y`` ``(m,)``, chosen for their
        error: they steer the run, but :attr:`uniform_error` leaves them out."""
        self.idx = torch.cat([self.idx, idx])
        self.y = torch.cat([self.y, y])
        self.keep = torch.cat([self.keep, torch.ones_like(y, dtype=torch.bool)])
        self.uniform = torch.cat([self.uniform, torch.zeros_like(y, dtype=torch.bool)])
        self.sid = torch.cat([self.sid, idx + self.offsets])

    def predict(self, cores: list[torch.Tensor]) -> torch.Tensor:
        return eval_indices(TT(cores), self.idx, max_batch=self.max_batch)

    def _den(self, y: torch.Tensor) -> float:
        den = float(torch.linalg.vector_norm(y))
        if den == 0.0:
            den = math.sqrt(max(y.numel(), 1)) * self.scale
        return den

    def error(self, pred: torch.Tensor) -> float:
        """Relative error over the set; also updates :attr:`slice_error`, :attr:`per_slice`,
        :attr:`abs_err`, :attr:`carriers` and :attr:`uniform_error`."""
        diff = torch.where(self.keep, pred - self.y, 0.0)
        self.abs_err = diff.abs()
        self.carriers = carriers(diff)
        y = self.y[self.keep]
        num = float(torch.linalg.vector_norm(diff))
        den = self._den(y)
        uni = self.keep & self.uniform
        den_u = self._den(self.y[uni])
        num_u = float(torch.linalg.vector_norm(diff[uni]))
        self.uniform_error = num_u / den_u if den_u > 0 else (0.0 if num_u == 0 else math.inf)
        if den == 0.0:
            self.slice_error = 0.0 if num == 0.0 else math.inf
            return self.slice_error
        # per slice: sqrt(mean of err^2 over its points) / sqrt(mean of f^2 over the whole set)
        d = self.sid.shape[1]
        sid = self.sid[self.keep].reshape(-1)
        e2 = (diff[self.keep] ** 2).repeat_interleave(d)
        sums = torch.zeros(self.n_slices, dtype=e2.dtype, device=e2.device).index_add_(0, sid, e2)
        counts = torch.bincount(sid, minlength=self.n_slices).to(e2.dtype)
        rms_f = den / math.sqrt(max(y.numel(), 1))
        per = (sums / counts.clamp_min(1.0)).sqrt() / rms_f
        self.slice_error = float(per.max()) if per.numel() else 0.0
        self.per_slice = per
        return num / den

    def worst(self, count: int, tol: float) -> torch.Tensor:
        """Up to ``count`` held-out multi-indices ``(q, d)`` whose last error exceeds ``tol``."""
        if self.abs_err.numel() != self.y.numel() or count <= 0:
            return self.idx[:0]
        order = self.abs_err.argsort(descending=True)[:count]
        return self.idx[order[self.abs_err[order] > tol]]
