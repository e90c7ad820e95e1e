"""Unconditioned global maximum / minimum of a whole TT (value and location), for bounds/scaling.

A heuristic for large TTs: it runs the TTGO search over all axes with the wide :data:`GLOBAL`
beam and refinement, and every reported value is an exact TT entry, so ``global_max`` is always
a lower bound of the true maximum (``global_min`` an upper bound of the true minimum). It is
exact when the TT has at most ``config.tail`` entries (it is then enumerated) and whenever
``config.k`` is at least the product of the sizes of the axes before the enumerated tail.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from ..tt.tensor import TT
from .ttgo import GLOBAL, TTGOConfig, argmax, argmin

__all__ = ["GlobalResult", "global_max", "global_min"]


class GlobalResult(NamedTuple):
    """An extreme entry of a TT.

    Attributes:
        value: 0-d tensor, the TT entry (dtype and device of the TT).
        index: ``(d,)`` long multi-index of the entry.
        point: ``(d,)`` float grid values at ``index`` (the index itself if the TT has no grid).
    """

    value: torch.Tensor
    index: torch.Tensor
    point: torch.Tensor


def _pack(res) -> GlobalResult:
    return GlobalResult(res.values[0], res.indices[0], res.actions[0])


def global_max(tt: TT, config: TTGOConfig | None = None) -> GlobalResult:
    """Largest entry of ``tt`` found by the TTGO search (see the module note on exactness).

    Args:
        tt: any TT (a grid is optional).
        config: search options (default :data:`ttdp.optim.GLOBAL`).

    Returns:
        :class:`GlobalResult`.
    """
    return _pack(argmax(tt, None, GLOBAL if config is None else config))


def global_min(tt: TT, config: TTGOConfig | None = None) -> GlobalResult:
    """Smallest entry of ``tt`` found by the TTGO search (as :func:`global_max`)."""
    return _pack(argmin(tt, None, GLOBAL if config is None else config))
