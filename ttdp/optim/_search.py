"""Candidate search over the action axes of a conditioned TT: beam or prioritized sampling, then
exact enumeration of a small tail of axes.

The action axes ``y_1 .. y_m`` split into a head ``y_1 .. y_{t}`` searched one axis at a time and
a tail ``y_{t+1} .. y_m`` whose ``T`` completions are enumerated exactly for every head candidate
with one GEMM against the precomputed ``(r_t, T)`` tail matrix. With ``t = 0`` the search is
exhaustive. Each head step extends every partial assignment by all ``n_j`` values of the next
axis and scores the extensions by the exact moments (or bounds) of their completions (see
:mod:`ttdp.optim._right`); the beam keeps the ``k`` best, sampling draws from them.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from ..tt.kernels import SliceTable, select_mv

__all__ = ["HeadStep", "SearchPlan", "search", "search_top"]


class HeadStep:
    """One head axis.

    Attributes:
        n: axis size.
        table: :class:`SliceTable` of the (signed) core, for extending kept beams.
        quad: ``(r r, n)`` with column ``y`` = ``vec(G[y] C C^T G[y]^T)``, so that
            ``(v outer v) @ quad`` is the mean of F^2 over the completions of each extension;
            or ``None`` when ``factor`` is cheaper.
        factor: ``(r, n c)`` = ``G[y] C`` side by side, so that the squared norms of the
            ``c``-blocks of ``v @ factor`` are those means; or ``None``. (The quadratic form
            moves ``2 r^2`` numbers per row, the factor about ``4 n c``; the smaller is kept.)
        mean: ``(r, n)`` matrix giving, per extension, the mean of F over its completions.
        mat: ``(r, n r')`` core matrix (used by the ``bound`` transform), ``hi``/``lo``:
            ``(r',)`` bounds of the completions.
        nms: neighbours along the axis are comparable (continuous axis with ``n >= 3``).
        periodic: the axis wraps (for neighbour comparisons).
    """

    def __init__(self, n, table, quad, factor, mean, mat, hi, lo, nms, periodic) -> None:
        self.n, self.table, self.quad, self.factor, self.mean = n, table, quad, factor, mean
        self.mat, self.hi, self.lo = mat, hi, lo
        self.nms, self.periodic = nms, periodic


class SearchPlan:
    """Everything the search needs, precomputed per TT (see ``ttgo.prepare``)."""

    def __init__(self, steps, tail, decode, stats0, method, k, transform, sigmas, alpha, diverse):
        self.steps: list[HeadStep] = steps
        self.tail: torch.Tensor = tail  # (r_t, T)
        self.decode: torch.Tensor = decode  # (T, m - t) long
        self.stats0 = stats0  # (r_k, c_0 + 1): moments of the whole action slice
        self.method, self.k, self.transform = method, k, transform
        self.sigmas, self.alpha, self.diverse = sigmas, alpha, diverse

    def per_state(self) -> int:
        """Largest temporary (elements) one state needs during the search."""
        p, most = 1, self.tail.shape[1]
        for st in self.steps:
            r = st.mean.shape[0]
            second = r * r if st.quad is not None else st.factor.shape[1]
            width = st.mat.shape[1] if self.transform == "bound" else second + 2 * st.n
            most = max(most, p * width, p * st.n * 3)
            p = self.k if self.method == "sample" else min(self.k, p * st.n)
        return max(most, p * self.tail.shape[1])


def _lower_bound(plan: SearchPlan, left: torch.Tensor) -> torch.Tensor:
    z = left @ plan.stats0
    mu = z[:, -1]
    var = (z[:, :-1].square().sum(dim=1) - mu.square()).clamp_min(0.0)
    return (mu - plan.sigmas * var.sqrt()).reshape(-1, 1, 1)


def _scores(plan, st: HeadStep, v: torch.Tensor, lb) -> torch.Tensor:
    """Scores ``(B, P, n)`` of all extensions of the ``(B, P, r)`` partial contractions ``v``."""
    b, p, r = v.shape
    if plan.transform == "bound":
        ext = (v.reshape(b * p, r) @ st.mat).reshape(b, p, st.n, -1)
        return ext.clamp_min(0.0) @ st.hi + ext.clamp_max(0.0) @ st.lo
    flat = v.reshape(b * p, r)
    if st.quad is not None:
        ms = (flat.unsqueeze(2) * flat.unsqueeze(1)).reshape(b * p, r * r) @ st.quad
        ms = ms.reshape(b, p, st.n)
    else:
        z = flat @ st.factor
        ms = z.mul_(z).reshape(b, p, st.n, -1).sum(dim=-1)
    if plan.transform == "square":
        return ms
    mu = (flat @ st.mean).reshape(b, p, st.n)
    if plan.transform == "shift":
        return mu - lb
    return ms + lb * (lb - 2.0 * mu)  # mean of (F - lb)^2


def _priority(st: HeadStep, sc: torch.Tensor) -> torch.Tensor:
    """Rank local maxima along a continuous axis above all other extensions (then by score)."""
    if st.periodic:
        around = F.max_pool1d(F.pad(sc, (1, 1), mode="circular"), 3, stride=1)
    else:
        around = F.max_pool1d(sc, 3, stride=1, padding=1)  # pads with -inf
    peak = sc >= around
    span = (sc.amax() - sc.amin()).abs() + 1.0
    return torch.where(peak, sc + span, sc)


def _sample(plan, sc: torch.Tensor, first: bool, gen: torch.Generator | None):
    b, p, n = sc.shape
    sc = sc.clamp_min(0.0)
    top = sc.amax(dim=-1, keepdim=True)
    probs = (sc / top.clamp_min(torch.finfo(sc.dtype).tiny)).pow(plan.alpha)
    probs = probs + (top <= 0).to(sc.dtype)  # degenerate row: uniform
    if first:
        y = torch.multinomial(probs.reshape(b, n), plan.k, replacement=True, generator=gen)
        return torch.zeros_like(y), y
    y = torch.multinomial(probs.reshape(b * p, n), 1, generator=gen).reshape(b, p)
    return torch.arange(p, device=sc.device).expand(b, p), y


def _head(
    plan: SearchPlan, left: torch.Tensor, gen: torch.Generator | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Beam or sampled search over the head axes: ``(hist (B, P, t) long, v (B, P, r_t))``,
    the kept partial assignments and their contractions with the head cores."""
    b = left.shape[0]
    dev = left.device
    v = left.unsqueeze(1)  # (B, P, r)
    hist = torch.empty(b, 1, 0, dtype=torch.long, device=dev)
    shifted = bool(plan.steps) and plan.transform in ("shift", "shift_square")
    lb = _lower_bound(plan, left) if shifted else None
    rows = torch.arange(b, device=dev).unsqueeze(1)
    for j, st in enumerate(plan.steps):
        p = v.shape[1]
        sc = _scores(plan, st, v, lb)
        if plan.method == "beam":
            key = _priority(st, sc) if plan.diverse and st.nms else sc
            kk = min(plan.k, p * st.n)
            flat = key.reshape(b, p * st.n).topk(kk, dim=1, sorted=False).indices
            parent, y = flat // st.n, flat % st.n
        else:
            parent, y = _sample(plan, sc, j == 0, gen)
        kk = y.shape[1]
        gidx = (rows * p + parent).reshape(-1)
        hist = torch.cat([hist.reshape(b * p, -1)[gidx].reshape(b, kk, -1), y.unsqueeze(2)], dim=2)
        v = select_mv(v.reshape(b * p, -1)[gidx], st.table, y.reshape(-1)).reshape(b, kk, -1)
    return hist, v


def _tail_values(plan: SearchPlan, v: torch.Tensor) -> torch.Tensor:
    """``(B, P, T)`` exact values of every tail completion of the ``(B, P, r_t)`` beams."""
    b, p, r = v.shape
    return (v.reshape(b * p, r) @ plan.tail).reshape(b, p, plan.tail.shape[1])


def search(
    plan: SearchPlan, left: torch.Tensor, gen: torch.Generator | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Best candidate per state.

    Args:
        plan: the precomputed plan.
        left: ``(B, r_k)`` left vectors.
        gen: random generator for ``method="sample"``.

    Returns:
        ``(indices (B, m) long, values (B,))``: action multi-index and its exact (signed) value.
    """
    hist, v = _head(plan, left, gen)
    b, p = v.shape[:2]
    big = plan.tail.shape[1]
    best, flat = _tail_values(plan, v).reshape(b, p * big).max(dim=1)
    parent, tail_idx = flat // big, flat % big
    idx = torch.cat([hist[torch.arange(b, device=v.device), parent], plan.decode[tail_idx]], dim=1)
    return idx, best


def search_top(
    plan: SearchPlan, left: torch.Tensor, gen: torch.Generator | None, top: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``top`` best candidates per state, best first.

    Each kept beam contributes its best tail completion, so the candidates differ in the head
    axes (distinct peaks when ``diverse``); with fewer beams than ``top`` the best completions
    overall are taken. The first candidate is :func:`search`'s answer.

    Returns:
        ``(indices (B, c, m) long, values (B, c))`` with ``c = min(top, candidates searched)``.
    """
    hist, v = _head(plan, left, gen)
    b, p = v.shape[:2]
    vals = _tail_values(plan, v)
    big = vals.shape[2]
    rows = torch.arange(b, device=v.device).unsqueeze(1)
    if p >= top:
        per_beam, tail_idx = vals.max(dim=2)  # (B, P)
        best, parent = per_beam.topk(top, dim=1)
        tail_idx = tail_idx.gather(1, parent)
    else:
        best, flat = vals.reshape(b, p * big).topk(min(top, p * big), dim=1)
        parent, tail_idx = flat // big, flat % big
    idx = torch.cat([hist[rows, parent], plan.decode[tail_idx]], dim=2)
    return idx, best


def _truncate(cmat: torch.Tensor, tol: float) -> torch.Tensor:
    """Fewest columns of ``cmat`` (rotated by its SVD) keeping all but ``tol`` of its energy."""
    u, sv, _ = torch.linalg.svd(cmat, full_matrices=False)
    energy = sv.square()
    tail = energy.flip(0).cumsum(0).flip(0)  # tail[i] = energy dropped when keeping i columns
    keep = int((tail > tol * energy.sum()).sum()) if tol > 0 else sv.shape[0]
    return u[:, : max(keep, 1)] * sv[: max(keep, 1)]


def make_step(
    core: torch.Tensor, stats, j: int, nms: bool, periodic: bool, tol: float, dtype
) -> HeadStep:
    """Build head step ``j`` from the float64 core and :class:`RightStats` (cast to ``dtype``).

    ``tol``: relative second-moment energy the scores may drop (the factor ``C`` is truncated
    to its leading singular directions; 0 keeps it exact).
    """
    r0, n, r1 = core.shape
    cmat, svec = _truncate(stats.C[j + 1], tol), stats.s[j + 1]
    half = torch.einsum("anb,bc->anc", core, cmat)
    c = half.shape[2]
    quad = factor = None
    if r0 * r0 < 2 * n * c:
        quad = torch.einsum("anc,enc->aen", half, half).reshape(r0 * r0, n).to(dtype)
    else:
        factor = half.reshape(r0, n * c).to(dtype)
    mean = torch.einsum("anb,b->an", core, svec)
    return HeadStep(
        n=n,
        table=SliceTable(core.to(dtype)),
        quad=quad,
        factor=factor,
        mean=mean.to(dtype),
        mat=core.reshape(r0, n * r1).to(dtype),
        hi=stats.hi[j + 1].to(dtype),
        lo=stats.lo[j + 1].to(dtype),
        nms=nms,
        periodic=periodic,
    )
