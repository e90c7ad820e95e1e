"""TTGO: argmax / argmin over the last axes of a TT, conditioned on points of the first axes.

Following Shetty et al., "Tensor Train for Global Optimization Problems in Robotics", the TT's
own structure proposes a few very good candidates (a beam search or prioritized sampling over
the action axes, scored by exact marginals of a non-negative transform of F), which are then
checked exactly. The last few action axes (at most ``config.tail`` combinations) are always
enumerated exactly for every candidate, which makes small action spaces exhaustive.

Typical use (a policy): ``prep = prepare(advantage, n_given=6)`` once, then
``argmax(prep, states).actions`` per control step or per solver sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import torch

from ..tt.grid import OutOfRange
from ..tt.tensor import TT
from ._right import right_stats, suffix_matrix, unravel_table
from ._search import SearchPlan, make_step, search
from .condition import GivenPlan, check_given
from .errors import TTGOError
from .refine import RefinePlan, coordinate_ascent

__all__ = [
    "TTGOConfig",
    "POLICY",
    "SOLVER",
    "EXACT",
    "GLOBAL",
    "ArgmaxResult",
    "Prepared",
    "prepare",
    "argmax",
    "argmin",
]

_METHODS = ("beam", "sample")
_TRANSFORMS = ("shift_square", "square", "shift", "bound")
# Elements of the per-chunk search temporaries (about 64 MB in float64).
_BUDGET = 2**23


def _bad(field: str, expected: str, got: object) -> TTGOError:
    return TTGOError(f"argument 'config.{field}': expected {expected}, got {got!r}")


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


@dataclass(frozen=True)
class TTGOConfig:
    """Options of the TTGO search (validated on construction).

    Attributes:
        method: ``"beam"`` (deterministic top-k over partial assignments) or ``"sample"``
            (prioritized sampling from the TT read as an unnormalized density).
        k: beams kept per axis, or samples drawn, per state (>= 1). Each is completed by all
            ``<= tail`` combinations of the trailing axes, and every completion is checked
            exactly. ``k >= prod(head axis sizes)`` makes the search exact.
        transform: non-negative transform of F whose exact marginals score a partial
            assignment: ``"shift_square"`` mean of ``(F - lb)^2`` over its completions,
            ``"square"`` mean of ``F^2`` (argmax of |F|, right only for F >= 0),
            ``"shift"`` mean of ``F - lb``, ``"bound"`` interval upper bound of the best
            completion (admissible, exact for rank-1 TTs, loose at high rank).
        shift_sigmas: the shift is ``lb = mean - shift_sigmas * std`` of F over the state's whole
            action slice (exact moments from the TT). ``>= sqrt(prod action sizes)`` makes
            ``lb`` a guaranteed lower bound; smaller values sharpen the score (1 measured best).
        alpha: sharpening exponent of ``"sample"``: each axis is drawn with probability
            proportional to score**alpha (> 0).
        score_tol: relative part of the second moment of F the scores may neglect: the moment
            factors are truncated to their leading singular directions, which makes scoring
            several times cheaper at high rank (0 = exact moments; 1e-4 cost no measurable gap
            in benchmarks/bench_ttgo.py).
        diverse: beam keeps local maxima of the score along continuous axes first, so the k
            beams cover k peaks instead of the k nodes around one peak.
        tail: enumerate the trailing action axes exactly while their size product is <= tail
            (the last axis always is). ``tail >= prod(action sizes)`` is brute force.
        refine: sweeps of coordinate ascent on the interpolated TT from the best candidate
            (0 = off); each sweep maximizes exactly along every continuous action axis.
        refine_window: each refinement step searches the nodes within ``+-refine_window`` of
            the current one (a bounded local search; cheaper at high rank); ``None`` searches
            the whole axis.
        refine_discrete: also move discrete action axes during refinement.
        max_batch: most states searched at once (memory bound; also capped by an element
            budget of about 64 MB).
        seed: seed of the generator used by ``"sample"`` (fresh per call: deterministic).
        out_of_range: states outside the grid: ``"clamp"`` (constant extrapolation, as
            :func:`ttdp.tt.eval_points`) or ``"raise"``.
    """

    method: Literal["beam", "sample"] = "beam"
    k: int = 10
    transform: Literal["shift_square", "square", "shift", "bound"] = "shift_square"
    shift_sigmas: float = 1.0
    alpha: float = 1.0
    score_tol: float = 1e-4
    diverse: bool = True
    tail: int = 256
    refine: int = 0
    refine_window: int | None = None
    refine_discrete: bool = False
    max_batch: int = 2**14
    seed: int = 0
    out_of_range: OutOfRange = "clamp"

    def __post_init__(self) -> None:
        if self.method not in _METHODS:
            raise _bad("method", f"one of {_METHODS}", self.method)
        if self.transform not in _TRANSFORMS:
            raise _bad("transform", f"one of {_TRANSFORMS}", self.transform)
        for name, lo in (("k", 1), ("tail", 1), ("refine", 0), ("max_batch", 1)):
            v = getattr(self, name)
            if not _is_int(v) or v < lo:
                raise _bad(name, f"an int >= {lo}", v)
        w = self.refine_window
        if w is not None and (not _is_int(w) or w < 1):
            raise _bad("refine_window", "None or an int >= 1", w)
        if not _is_int(self.seed):
            raise _bad("seed", "an int", self.seed)
        for name, strict in (("shift_sigmas", False), ("alpha", True), ("score_tol", False)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v < 0 or (strict and v == 0):
                raise _bad(name, "a finite number " + ("> 0" if strict else ">= 0"), v)
        for name in ("diverse", "refine_discrete"):
            if not isinstance(getattr(self, name), bool):
                raise _bad(name, "a bool", getattr(self, name))
        if self.out_of_range not in ("clamp", "raise"):
            raise _bad("out_of_range", "'clamp' or 'raise'", self.out_of_range)


#: Default, for policies (lowest latency): beam of 10 with the shifted-square transform.
POLICY = TTGOConfig()
#: For solver sweeps over large batches: POLICY plus one sweep of coordinate refinement
#: (about 8x smaller mean gap for about 1.3-1.5x the time in benchmarks/bench_ttgo.py).
SOLVER = TTGOConfig(refine=1)
#: Exhaustive search (brute force: one GEMM with the precomputed (r, prod sizes) action matrix)
#: for action spaces of up to 2**16 combinations.
EXACT = TTGOConfig(tail=2**16)
#: Unconditioned global max/min: wide beam, long exact tail, refinement over all axes.
GLOBAL = TTGOConfig(k=512, tail=4096, refine=4, refine_discrete=True)


class ArgmaxResult(NamedTuple):
    """Best actions per state.

    Attributes:
        actions: ``(N, d - k)`` float grid values of the chosen action nodes (discrete axes
            carry their values), dtype and device of the TT.
        indices: ``(N, d - k)`` long node indices of the actions.
        values: ``(N,)`` exact interpolated TT values ``F(given, actions)``.
    """

    actions: torch.Tensor
    indices: torch.Tensor
    values: torch.Tensor


class Prepared:
    """Per-TT precomputation for repeated :func:`argmax` / :func:`argmin` calls (read-only).

    Built by :func:`prepare`; holds the conditioning tables, the right environments, the tail
    matrix, refinement tables and the action node values, on the TT's device and dtype.
    """

    def __init__(self, tt: TT, n_given: int, config: TTGOConfig, minimize: bool) -> None:
        self.tt, self.n_given, self.config, self.minimize = tt, n_given, config, minimize
        self.sign = -1.0 if minimize else 1.0
        dev, dt = tt.device, tt.dtype
        self.given = GivenPlan(tt, n_given, config.out_of_range)
        ycores = [c.to(torch.float64) for c in tt.cores[n_given:]]
        ycores[0] = ycores[0] * self.sign
        sizes = tuple(c.shape[1] for c in ycores)
        m = len(sizes)
        self.m = m
        t = m - 1  # head length: first axis of the tail
        while t > 0 and math.prod(sizes[t - 1 :]) <= config.tail:
            t -= 1
        grid = tt.grid[n_given:] if tt.grid is not None else None
        axes = grid.axes if grid is not None else None
        stats = right_stats(ycores, t)
        steps = []
        for j in range(t):
            cont = axes is not None and not axes[j].is_discrete
            nms, periodic = cont and sizes[j] >= 3, cont and axes[j].periodic
            steps.append(make_step(ycores[j], stats, j, nms, periodic, config.score_tol, dt))
        tail = suffix_matrix(ycores[t:]).to(dt)
        decode = unravel_table(sizes[t:], dev)
        stats0 = torch.cat([stats.C[0], stats.s[0].unsqueeze(1)], dim=1).to(dt)
        self.search = SearchPlan(
            steps,
            tail,
            decode,
            stats0,
            config.method,
            config.k,
            config.transform,
            float(config.shift_sigmas),
            float(config.alpha),
            config.diverse,
        )
        if axes is None:
            cont_axes = list(range(m))
        else:
            cont_axes = [j for j in range(m) if config.refine_discrete or not axes[j].is_discrete]
        self.refine = None
        if config.refine:
            periodic = [a.periodic for a in axes] if axes is not None else [False] * m
            signed = [c.to(dt) for c in ycores]
            self.refine = RefinePlan(signed, cont_axes, periodic, config.refine_window)
        if axes is None:
            nodes = [torch.arange(n, device=dev, dtype=dt) for n in sizes]
        else:
            nodes = [a.node_tensor(device=dev, dtype=dt) for a in axes]
        self._nodes = torch.cat(nodes)
        self._offsets = torch.tensor([0, *sizes[:-1]], device=dev).cumsum(0)
        per = max(self.search.per_state(), self.refine.per_state() if self.refine else 1)
        self.chunk = max(1, min(config.max_batch, _BUDGET // per, self.given.chunk()))

    def actions(self, indices: torch.Tensor) -> torch.Tensor:
        """``(N, m)`` long action indices -> ``(N, m)`` float grid values."""
        return self._nodes[indices + self._offsets]

    def __repr__(self) -> str:
        return (
            f"Prepared(shape={self.tt.shape}, n_given={self.n_given}, "
            f"head={len(self.search.steps)}, tail={self.search.tail.shape[1]}, "
            f"minimize={self.minimize})"
        )


def prepare(
    tt: TT, n_given: int, config: TTGOConfig | None = None, *, minimize: bool = False
) -> Prepared:
    """Precompute what :func:`argmax` (or :func:`argmin`) needs for ``tt``.

    Args:
        tt: TT over ``(x, y)``; needs a grid when ``n_given > 0``. Its first ``n_given`` axes
            are the conditioned ``x``, the rest the searched ``y``.
        n_given: number of conditioned axes, ``0 <= n_given < tt.d``.
        config: search options (default :data:`POLICY`).
        minimize: prepare for :func:`argmin` instead.

    Returns:
        A :class:`Prepared`, valid as long as the TT's cores are not modified.
    """
    if not isinstance(tt, TT):
        raise TTGOError(f"argument 'tt': expected a TT, got {type(tt).__name__}")
    if not _is_int(n_given) or not 0 <= n_given < tt.d:
        raise TTGOError(f"argument 'n_given': expected an int in [0, {tt.d - 1}], got {n_given!r}")
    config = POLICY if config is None else config
    if not isinstance(config, TTGOConfig):
        raise TTGOError(f"argument 'config': expected a TTGOConfig, got {type(config).__name__}")
    for j, c in enumerate(tt.cores):
        if not bool(torch.isfinite(c).all()):
            raise TTGOError(f"argument 'tt': core {j} holds NaN or inf")
    return Prepared(tt, n_given, config, minimize)


def resolve(
    tt: TT | Prepared, given: torch.Tensor | None, config: TTGOConfig | None, minimize: bool
) -> Prepared:
    """The :class:`Prepared` a search call works with: ``tt`` itself when it is one (then
    ``config`` must be None or its own), else :func:`prepare` with ``n_given`` read from the
    width of ``given`` (``(N, k)`` float, or None for ``k = 0``).

    Raises:
        TTGOError: a Prepared of the other direction or with another config, ``given`` of the
            wrong form, no axis left to search.
    """
    if isinstance(tt, Prepared):
        if config is not None and config != tt.config:
            raise TTGOError("argument 'config': a Prepared carries its own config; pass None")
        if tt.minimize != minimize:
            want, have = ("argmin", "argmax") if minimize else ("argmax", "argmin")
            raise TTGOError(f"argument 'tt': this Prepared was made for {have}, not {want}")
        return tt
    if not isinstance(tt, TT):
        raise TTGOError(f"argument 'tt': expected a TT or Prepared, got {type(tt).__name__}")
    if given is None:
        k = 0
    elif isinstance(given, torch.Tensor) and given.ndim == 2:
        k = given.shape[1]
        if k >= tt.d:
            raise TTGOError(
                f"argument 'given': expected shape (N, k) with k < d = {tt.d} (at least one "
                f"axis left to optimize), got {tuple(given.shape)}"
            )
    else:
        got = tuple(given.shape) if isinstance(given, torch.Tensor) else type(given).__name__
        raise TTGOError(f"argument 'given': expected a (N, k) float tensor or None, got {got}")
    return prepare(tt, k, config, minimize=minimize)


def _run(prep: Prepared, given: torch.Tensor | None) -> ArgmaxResult:
    tt = prep.tt
    dev, dt = tt.device, tt.dtype
    if given is None:
        if prep.n_given:
            raise TTGOError(f"argument 'given': expected a (N, {prep.n_given}) tensor, got None")
        x = torch.empty(1, 0, device=dev, dtype=dt)
    else:
        x = check_given(given, prep.n_given, dt, dev)
    n = x.shape[0]
    gen = None
    if prep.config.method == "sample":
        gen = torch.Generator(device=dev).manual_seed(prep.config.seed)
    if n <= prep.chunk:
        idx, val = _chunk(prep, x, gen)
    else:
        parts = [_chunk(prep, x[s : s + prep.chunk], gen) for s in range(0, n, prep.chunk)]
        idx = torch.cat([p[0] for p in parts])
        val = torch.cat([p[1] for p in parts])
    if prep.minimize:
        val = -val
    return ArgmaxResult(prep.actions(idx), idx, val)


def _chunk(prep: Prepared, x: torch.Tensor, gen) -> tuple[torch.Tensor, torch.Tensor]:
    left = prep.given.left(x)
    idx, val = search(prep.search, left, gen)
    if prep.refine is not None:
        idx, val = coordinate_ascent(prep.refine, left, idx, val, prep.config.refine)
    return idx, val


def argmax(
    tt: TT | Prepared, given: torch.Tensor | None = None, config: TTGOConfig | None = None
) -> ArgmaxResult:
    """Maximize a TT over its last axes for each given point of its first axes.

    Args:
        tt: TT over ``(x, y)`` (with a grid when ``given`` is not None), or a :class:`Prepared`
            from :func:`prepare` (then ``config`` must be None).
        given: ``(N, k)`` float points of the first ``k`` axes in grid units (discrete axes
            carry their values; outside the grid: see ``config.out_of_range``), finite; or
            ``None`` for one unconditioned search over all axes (``N = 1``).
        config: search options (default :data:`POLICY`).

    Returns:
        :class:`ArgmaxResult` with ``actions (N, d - k)``, ``indices (N, d - k)`` and ``values
        (N,)``, on the TT's device and dtype. Values are exact TT values at the returned
        actions; optimality is guaranteed only for exhaustive settings (see
        :class:`TTGOConfig`).

    Raises:
        TTGOError: ``given`` has the wrong width, is not floating, or holds NaN/inf; bad config.
    """
    return _run(resolve(tt, given, config, False), given)


def argmin(
    tt: TT | Prepared, given: torch.Tensor | None = None, config: TTGOConfig | None = None
) -> ArgmaxResult:
    """Minimize a TT over its last axes for each given point (as :func:`argmax`, for ``-F``).

    Returns:
        :class:`ArgmaxResult` whose ``values`` are the TT values (not negated) at the minimizers.
    """
    return _run(resolve(tt, given, config, True), given)
