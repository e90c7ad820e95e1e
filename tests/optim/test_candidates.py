"""top_actions against brute force over all action nodes (ttgo_reference)."""

from __future__ import annotations

import math

import pytest
import torch
from ttgo_reference import brute_force, random_points, random_tt

from ttdp.optim import TTGOConfig, TTGOError, argmax, prepare, top_actions
from ttdp.tt import eval_points

X_KINDS = ["u", "p", "d"]
X_SIZES = [6, 5, 3]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("tail", [1, 12])
def test_exhaustive_beam_gives_best_completion_per_head(seed, tail):
    g = torch.Generator().manual_seed(seed)
    y_sizes = [5, 3, 4]
    tt = random_tt(X_SIZES + y_sizes, X_KINDS + ["u", "d", "p"], 4, g)
    x = random_points(tt.grid[:3], 9, g)
    # tail=1: head (5, 3), tail 4; tail=12: head (5,), tail 3*4.
    n_tail = 4 if tail == 1 else 12
    heads = math.prod(y_sizes) // n_tail
    cfg = TTGOConfig(k=heads, tail=tail)
    ref = brute_force(tt, x).reshape(9, heads, n_tail).amax(dim=2).sort(dim=1, descending=True)
    res = top_actions(tt, x, 4, cfg)
    assert res.indices.shape == (9, 4, 3) and res.values.shape == (9, 4)
    assert torch.allclose(res.values, ref.values[:, :4], atol=1e-10, rtol=0)
    # every returned value is the TT at that action, and the heads are distinct
    ev = eval_points(tt, torch.cat([x.repeat_interleave(4, 0), res.actions.reshape(-1, 3)], 1))
    assert torch.allclose(res.values.reshape(-1), ev, atol=1e-10, rtol=0)
    head_of = res.indices[:, :, : 3 - (1 if tail == 1 else 2)]
    for i in range(9):
        assert len({tuple(h.tolist()) for h in head_of[i]}) == 4


@pytest.mark.parametrize("cfg", [TTGOConfig(k=6), TTGOConfig(k=6, refine=1),
                                 TTGOConfig(k=6, method="sample", seed=3)])
def test_first_candidate_is_argmax_and_rest_sorted(cfg):
    g = torch.Generator().manual_seed(7)
    tt = random_tt(X_SIZES + [9, 8, 3], X_KINDS + ["u", "u", "d"], 5, g)
    x = random_points(tt.grid[:3], 40, g)
    prep = prepare(tt, 3, cfg)
    best = argmax(prep, x)
    res = top_actions(prep, x, 5)
    assert torch.equal(res.indices[:, 0], best.indices)
    assert torch.allclose(res.values[:, 0], best.values, atol=1e-12, rtol=0)
    rest = res.values[:, 1:]
    assert bool((rest[:, :-1] >= rest[:, 1:]).all())
    if cfg.method == "beam":
        assert bool((res.values[:, 0] >= res.values[:, 1]).all())
    # chunking does not change the answer
    small = top_actions(tt, x, 5, TTGOConfig(**{**cfg.__dict__, "max_batch": 7}))
    assert torch.equal(small.indices, res.indices)


def test_more_than_available_and_bad_count():
    g = torch.Generator().manual_seed(3)
    tt = random_tt(X_SIZES + [2, 3], X_KINDS + ["d", "u"], 3, g)
    x = random_points(tt.grid[:3], 5, g)
    res = top_actions(tt, x, 50, TTGOConfig(k=2, tail=1))  # 2 beams x 3 tail nodes
    assert res.indices.shape == (5, 6, 2)
    ref = brute_force(tt, x).sort(dim=1, descending=True).values
    assert torch.allclose(res.values, ref, atol=1e-10, rtol=0)
    for bad in (0, -1, 2.5, True):
        with pytest.raises(TTGOError, match="count"):
            top_actions(tt, x, bad)
    with pytest.raises(TTGOError, match="given"):
        top_actions(tt, torch.zeros(2, 5, dtype=torch.float64), 2)  # nothing left
