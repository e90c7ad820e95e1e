"""The action side of :class:`~ttdp.runtime.PolicyRuntime`, and its TTGO fallback.

What does not depend on the state is computed once per policy: the action-side cores contracted
over the whole action grid into one ``(r_s, P)`` matrix, the ``(P, m)`` table of the actions'
values, and the cost prediction of the acting methods. The fallback for action grids too large
to enumerate runs TTGO (:func:`ttdp.optim.argmax`) on the advantage TT; :func:`score_all`
evaluates every action of a few states from the TT (the domain constraint of that method).
"""

from __future__ import annotations

import math
from typing import Any

import torch

from ..tt.grid import Grid
from ._batch import flops_per_state
from .cost import predict

__all__ = ["contract_actions", "action_table", "predict_seconds", "score_all", "TTGOFallback"]


def contract_actions(action_cores: list[torch.Tensor]) -> torch.Tensor:
    """The action-side cores ``(r_s, n_1, r_1), ...`` contracted over the action grid:
    ``(r_s, P)`` float64, ``P`` raveled over the action axes in TT order."""
    x = action_cores[0].to(torch.float64)
    r = x.shape[0]
    x = x.reshape(-1, x.shape[2])
    for c in action_cores[1:]:
        c = c.to(torch.float64)
        x = (x @ c.reshape(c.shape[0], -1)).reshape(-1, c.shape[2])
    return x.reshape(r, -1)


def action_table(action_grid_tt: Grid, action_inv: list[int]) -> torch.Tensor:
    """``(P, m)`` float64 values of every action-grid combination (raveled in TT order, as
    :func:`contract_actions`), columns in natural order (``action_inv[i]``: TT position of
    natural axis ``i``)."""
    sizes = action_grid_tt.shape
    flat = torch.arange(math.prod(sizes))
    cols = []
    for j in reversed(range(len(sizes))):
        cols.append(flat % sizes[j])
        flat = flat // sizes[j]
    idx = torch.stack(cols[::-1], 1)
    vals = action_grid_tt.values(idx, dtype=torch.float64)  # (P, m), TT order
    return vals[:, action_inv].contiguous()


def predict_seconds(cores: list[torch.Tensor], state_grid_tt: Grid, n_actions: int, *,
                    factored: bool, itemsize: int, beam: int) -> dict[str, float]:
    """:func:`ttdp.runtime.cost.predict` of a TT policy: ``cores`` in TT order (state axes
    first), ``factored``: the one-state path uses the factored action side."""
    ns = state_grid_tt.d
    ranks = [1] + [int(c.shape[2]) for c in cores]
    shape = [int(c.shape[1]) for c in cores]
    single = sum((1 if a.is_discrete else 2) * ranks[j] * ranks[j + 1]
                 for j, a in enumerate(state_grid_tt.axes) if j > 0)
    if factored:
        r_s, n1, r1 = ranks[ns], shape[ns], ranks[ns + 1]
        single += r_s * n1 * r1 + r1 * (n_actions // n1)
    else:
        single += ranks[ns] * n_actions
    return predict(ranks, shape, ns, single_elements=single,
                   batch_macs=flops_per_state(cores[:ns], n_actions),
                   itemsize=itemsize, beam=int(beam))


def score_all(cores: list[torch.Tensor], grid_tt: Grid, action_order: tuple[int, ...],
              x: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """``A`` at every action of ``table`` for each state: ``(k, n)`` projected states (TT
    order), ``(P, m)`` actions (natural order) -> ``(k, P)`` (dtype and device of ``x``)."""
    from ..tt.evaluate import eval_points
    from ..tt.tensor import TT

    k, p = x.shape[0], table.shape[0]
    tt = TT([c.to(device=x.device, dtype=x.dtype) for c in cores], grid_tt)
    acts = table[:, list(action_order)]
    pts = torch.cat([x.repeat_interleave(p, 0), acts.repeat(k, 1)], dim=1)
    return eval_points(tt, pts, out_of_range="clamp").view(k, p)


class TTGOFallback:
    """TTGO over the action grid, prepared once per device and dtype.

    Args:
        cores: the advantage TT's cores (TT order). grid_tt: its grid (TT order).
        n_state: number of state axes. config: TTGO settings (``None``: the policy defaults).
        action_inv: TT position of each natural action axis.
    """

    def __init__(self, cores: list[torch.Tensor], grid_tt: Grid, n_state: int, config: Any,
                 action_inv: list[int]) -> None:
        self.cores, self.grid_tt, self.n_state = cores, grid_tt, n_state
        self.config, self.action_inv = config, action_inv
        self._prepared: dict[tuple[str, torch.dtype], Any] = {}

    def act(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, n)`` projected states (TT order) -> ``(N, m)`` actions (natural order)."""
        from ..optim import argmax, prepare
        from ..tt.tensor import TT

        key = (str(x.device), x.dtype)
        prep = self._prepared.get(key)
        if prep is None:
            tt = TT([c.to(device=x.device, dtype=x.dtype) for c in self.cores], self.grid_tt)
            prep = prepare(tt, self.n_state, self.config)
            self._prepared[key] = prep
        acts = argmax(prep, x).actions.to(device=x.device, dtype=x.dtype)
        return acts[:, self.action_inv]
