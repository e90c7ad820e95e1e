"""Several good actions per state from TTGO's search, for callers that re-rank them by an
exact criterion (the solver's one-step lookahead ranks them by the true Bellman backup).

The search keeps ``config.k`` beams per state anyway; :func:`top_actions` returns the best
completion of each of the ``count`` best beams instead of only the best one. The first
candidate is exactly :func:`ttdp.optim.argmax`'s answer (refined the same way), so re-ranking
by the TT's own values never does worse than the argmax.
"""

from __future__ import annotations

import torch

from ..tt.tensor import TT
from ._search import search_top
from .condition import check_given
from .errors import TTGOError
from .refine import coordinate_ascent
from .ttgo import ArgmaxResult, Prepared, TTGOConfig, resolve

__all__ = ["top_actions"]


def top_actions(
    tt: TT | Prepared,
    given: torch.Tensor,
    count: int,
    config: TTGOConfig | None = None,
) -> ArgmaxResult:
    """The ``count`` best actions TTGO finds for each given point, best first.

    Args:
        tt: TT over ``(x, y)`` with a grid, or a :class:`Prepared` (then ``config`` is None).
        given: ``(N, k)`` float points of the first ``k`` axes in grid units, finite.
        count: candidates per point (>= 1). At most one per kept beam (``config.k``) when
            ``count <= k``, else the best tail completions overall; never more than exist.
        config: search options (default :data:`ttdp.optim.POLICY`).

    Returns:
        :class:`ArgmaxResult` with ``actions (N, c, d - k)``, ``indices (N, c, d - k)`` and
        ``values (N, c)`` (exact TT values, best first), ``c <= count``; column 0 equals
        :func:`ttdp.optim.argmax`.

    Raises:
        TTGOError: bad ``count`` or ``given`` (as :func:`ttdp.optim.argmax`).
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise TTGOError(f"argument 'count': expected an int >= 1, got {count!r}")
    if given is None:
        raise TTGOError("argument 'given': expected a (N, k) float tensor, got None")
    prep = resolve(tt, given, config, False)
    x = check_given(given, prep.n_given, prep.tt.dtype, prep.tt.device)
    gen = None
    if prep.config.method == "sample":
        gen = torch.Generator(device=x.device).manual_seed(prep.config.seed)
    parts = [_chunk(prep, x[s : s + prep.chunk], gen, count)
             for s in range(0, max(x.shape[0], 1), prep.chunk)]
    idx = torch.cat([p[0] for p in parts])
    val = torch.cat([p[1] for p in parts])
    n, c, m = idx.shape
    return ArgmaxResult(prep.actions(idx.reshape(n * c, m)).reshape(n, c, m), idx, val)


def _chunk(prep: Prepared, x: torch.Tensor, gen, count: int):
    left = prep.given.left(x)
    idx, val = search_top(prep.search, left, gen, count)
    if prep.refine is not None and idx.shape[0]:
        best, best_val = coordinate_ascent(
            prep.refine, left, idx[:, 0].contiguous(), val[:, 0].contiguous(), prep.config.refine
        )
        idx = torch.cat([best.unsqueeze(1), idx[:, 1:]], dim=1)
        val = torch.cat([best_val.unsqueeze(1), val[:, 1:]], dim=1)
    return idx, val
