"""The domain constraint of a policy: where the chosen action is not admissible, the best
admissible action node by exact scores. Shared by :class:`ttdp.dp.Policy` and
:class:`ttdp.runtime.PolicyRuntime`, so both give the same actions."""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = ["CANDIDATES", "enforce"]

#: Actions per state (best first by score) checked against the constraint before all of them.
CANDIDATES = 32


def enforce(admissible: Callable, states: torch.Tensor, acts: torch.Tensor,
            scores: Callable, table: torch.Tensor, *, max_pairs: int | None = None
            ) -> torch.Tensor:
    """Replace inadmissible actions by the best admissible action node.

    Args:
        admissible: ``admissible(states (N, n), actions (N, m)) -> (N,) bool``.
        states: ``(N, n)`` float, as ``admissible`` takes them.
        acts: ``(N, m)`` float chosen actions.
        scores: ``scores(rows (k,) long) -> (k, P)`` scores of every action node for those rows.
        table: ``(P, m)`` float, the action nodes (natural order, columns as ``acts``).
        max_pairs: most (state, action) pairs scored or stepped at once (``None``: no bound).

    Returns:
        ``(N, m)``: ``acts`` where admissible; elsewhere the best-scoring admissible node (the
        model is stepped for the best :data:`CANDIDATES` nodes of a row first, and for every
        node only where none of those is); rows with no admissible node keep their action.
    """
    if acts.ndim != 2 or table.ndim != 2 or table.shape[1] != acts.shape[1]:
        raise ValueError(
            f"arguments 'acts', 'table': expected (N, m) and (P, m) tensors, got "
            f"{tuple(acts.shape)} and {tuple(table.shape)}"
        )
    if states.ndim != 2 or states.shape[0] != acts.shape[0]:
        raise ValueError(
            f"argument 'states': expected ({acts.shape[0]}, n), got {tuple(states.shape)}"
        )
    ok = admissible(states, acts)
    if bool(ok.all()):
        return acts
    acts = acts.clone()
    bad = (~ok).nonzero().squeeze(1)
    p = table.shape[0]
    per = bad.numel() if max_pairs is None else max(1, max_pairs // p)
    for start in range(0, bad.numel(), per):
        _fill(admissible, states, acts, scores, table, bad[start : start + per])
    return acts


def _fill(admissible, states, acts, scores, table, bad) -> None:
    p, k = table.shape[0], bad.numel()
    val = scores(bad)  # (k, P)
    top = min(CANDIDATES, p)
    cand = val.topk(top, dim=1).indices
    adm = admissible(states[bad].repeat_interleave(top, 0),
                     table[cand.reshape(-1)]).view(k, top)
    has = adm.any(dim=1)
    first = adm.to(torch.int8).argmax(dim=1)
    acts[bad[has]] = table[cand[has, first[has]]]
    rest = (~has).nonzero().squeeze(1)
    if rest.numel() and top < p:
        r = bad[rest]
        adm = admissible(states[r].repeat_interleave(p, 0),
                         table.repeat(r.numel(), 1)).view(r.numel(), p)
        best = val[rest].masked_fill(~adm, -float("inf")).argmax(dim=1)
        got = adm.any(dim=1)
        acts[r[got]] = table[best[got]]
