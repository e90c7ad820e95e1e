"""Warm-started TT-Cross: start from a previous TT where that helps, redo it cold where it misled.

The rules, for every caller that refits a function that changed a little (value iteration):

1. A start whose norm is 0 (e.g. ``V^0 = 0``) holds no pivot information: the cross starts cold.
2. A cross only ever adds pivots, so a start at the rank cap could not adapt to the new
   function: the start is first truncated to at most ``rank_fraction * max_rank``.
3. If the warm cross's validation error exceeds ``retry_factor * eps``, the start misled it: the
   cross is redone cold and whichever result is more accurate is kept (a cold cross that runs out
   of sweeps can be worse than the warm one it would replace).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import torch

from .._validate import check_positive, check_probability
from .cross import CrossConfig, CrossResult, cross
from .grid import Grid
from .ops import norm
from .round import round as tt_round
from .tensor import TT

__all__ = ["WarmConfig", "WarmResult", "warm_cross"]


@dataclass(frozen=True)
class WarmConfig:
    """How :func:`warm_cross` uses a start.

    Attributes:
        enabled: use the start at all (``False``: every cross is cold).
        rank_fraction: the start is truncated to at most this fraction of the rank cap, in
            ``(0, 1]``.
        retry_factor: a warm cross whose validation error exceeds ``retry_factor * eps`` is
            redone cold (``> 0``).
    """

    enabled: bool = True
    rank_fraction: float = 0.5
    retry_factor: float = 10.0

    def __post_init__(self) -> None:
        check_probability("rank_fraction", self.rank_fraction)
        if self.rank_fraction == 0:
            raise ValueError("argument 'rank_fraction': expected a number in (0, 1], got 0")
        check_positive("retry_factor", self.retry_factor)


class WarmResult(NamedTuple):
    """The kept cross result and the work of all attempts.

    Attributes:
        result: the :class:`~ttdp.tt.CrossResult` kept (its ``info.stop_reason`` says why that
            cross stopped).
        evaluations: function evaluations of all attempts.
        sweeps: sweeps of all attempts.
        retried: whether a cold retry ran.
    """

    result: CrossResult
    evaluations: int
    sweeps: int
    retried: bool


def warm_cross(
    fn: Callable[[torch.Tensor], torch.Tensor],
    grid: Grid,
    config: CrossConfig,
    start: TT | None,
    warm: WarmConfig | None = None,
) -> WarmResult:
    """:func:`~ttdp.tt.cross` of ``fn`` on ``grid``, warm-started from ``start`` by the rules
    of this module.

    Args:
        fn: batched function ``(N, d)`` points -> ``(N,)`` (see :func:`~ttdp.tt.cross`).
        grid: the grid.
        config: the cross settings (``eps`` and ``max_rank`` also set the warm-start rules).
        start: the previous TT on a grid of the same shape, or ``None`` (cold).
        warm: the rules' settings (default :class:`WarmConfig`).

    Returns:
        :class:`WarmResult`.
    """
    warm = WarmConfig() if warm is None else warm
    if not isinstance(config, CrossConfig):
        raise TypeError(f"argument 'config': expected a CrossConfig, got {type(config).__name__}")
    if start is not None and (not warm.enabled or float(norm(start)) == 0.0):
        start = None
    if start is not None:
        cap = max(1, int(warm.rank_fraction * config.max_rank))
        if start.max_rank > cap:
            start = tt_round(start, 0.0, max_rank=cap)
    res = cross(fn, grid, config, start=start)
    evals, sweeps = int(res.info.evaluations), int(res.info.sweeps)
    if start is None or res.info.error <= warm.retry_factor * config.eps:
        return WarmResult(res, evals, sweeps, False)
    cold = cross(fn, grid, config, start=None)
    evals += int(cold.info.evaluations)
    sweeps += int(cold.info.sweeps)
    kept = cold if cold.info.error <= res.info.error else res
    return WarmResult(kept, evals, sweeps, True)
