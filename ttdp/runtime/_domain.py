"""The domain constraint in :class:`~ttdp.runtime.PolicyRuntime`: the best admissible action.

Mirrors ``ttdp.dp.Policy``'s rule, so the runtime with ``admissible=problem.admissible`` gives
the same actions as ``Policy(..., admissible=problem.admissible)`` with exact scores.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = ["CANDIDATES", "enforce"]

#: Actions per state checked against the constraint first (as ``ttdp.dp.Policy``).
CANDIDATES = 32


def enforce(admissible: Callable, states: torch.Tensor, acts: torch.Tensor,
            scores: Callable, table: torch.Tensor) -> torch.Tensor:
    """Rows whose action is not admissible: the best admissible action instead (rows with
    no admissible action keep theirs, as :class:`ttdp.dp.Policy`). ``scores(rows)`` gives
    the ``(k, P)`` scores of those rows; ``table`` the ``(P, m)`` actions. As ``Policy``,
    the model is stepped for the best :data:`CANDIDATES` actions of each row first (in
    order of score), and for every action only where none of those is admissible."""
    ok = admissible(states, acts)
    if bool(ok.all()):
        return acts
    bad = (~ok).nonzero().squeeze(1)
    p = table.shape[0]
    k = bad.numel()
    val = scores(bad)  # (k, P)
    top = min(CANDIDATES, p)
    cand = val.topk(top, dim=1).indices
    adm = admissible(states[bad].repeat_interleave(top, 0),
                     table[cand.reshape(-1)]).view(k, top)
    has = adm.any(dim=1)
    first = adm.to(torch.int8).argmax(dim=1)
    acts = acts.clone()
    acts[bad[has]] = table[cand[has, first[has]]]
    rest = (~has).nonzero().squeeze(1)
    if rest.numel() and top < p:
        r = bad[rest]
        adm = admissible(states[r].repeat_interleave(p, 0),
                         table.repeat(r.numel(), 1)).view(r.numel(), p)
        best = val[rest].masked_fill(~adm, -float("inf")).argmax(dim=1)
        got = adm.any(dim=1)
        acts[r[got]] = table[best[got]]
    return acts
