"""TTGO argmax/argmin against brute force over all action nodes (via ttdp.tt.eval_points)."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from ttgo_reference import (
    brute_force,
    brute_force_eval_points,
    dense,
    random_points,
    random_tt,
)

from ttdp.optim import (
    EXACT,
    TTGOConfig,
    TTGOError,
    argmax,
    argmin,
    prepare,
)
from ttdp.tt import eval_points

X_KINDS = ["u", "p", "d"]
X_SIZES = [6, 5, 3]


def _check_consistent(tt, x, res):
    """Returned values are the TT at (x, actions), and actions are the grid values of indices."""
    k = x.shape[1]
    assert torch.equal(res.actions, tt.grid[k:].values(res.indices).to(tt.dtype))
    ev = eval_points(tt, torch.cat([x.to(tt.dtype), res.actions], 1))
    assert torch.allclose(res.values, ev, atol=1e-10 * (1 + ev.abs().max()), rtol=0)


def test_reference_matches_eval_points():
    g = torch.Generator().manual_seed(0)
    tt = random_tt(X_SIZES + [4, 3, 5], X_KINDS + ["n", "d", "p"], 3, g)
    x = random_points(tt.grid[:3], 6, g, margin=0.2)
    assert torch.allclose(brute_force(tt, x), brute_force_eval_points(tt, x), atol=1e-12)


case = st.tuples(
    st.integers(0, 10**6),  # seed
    st.integers(1, 20),  # rank
    st.lists(st.tuples(st.integers(2, 30), st.sampled_from("upnd")), min_size=2, max_size=4),
)


@settings(max_examples=25, deadline=None)
@given(case)
def test_beam_exact_when_k_covers_all(c):
    seed, rank, yax = c
    sizes = [n for n, _ in yax]
    while math.prod(sizes) > 4000:  # keep brute force small: shrink the largest axis
        i = max(range(len(sizes)), key=sizes.__getitem__)
        sizes[i] = max(2, sizes[i] // 2)
    g = torch.Generator().manual_seed(seed)
    tt = random_tt(X_SIZES + sizes, X_KINDS + [kd for _, kd in yax], rank, g)
    x = random_points(tt.grid[:3], 8, g)
    ref = brute_force(tt, x)
    best = ref.max(1).values
    for tail in (1, 64):  # pure beam over all but the last axis / with an exact tail
        res = argmax(tt, x, TTGOConfig(k=math.prod(sizes), tail=tail))
        _check_consistent(tt, x, res)
        assert torch.allclose(res.values, best, atol=1e-10 * (1 + best.abs().max()), rtol=0)
    low = argmin(tt, x, TTGOConfig(k=math.prod(sizes), tail=1))
    assert torch.allclose(low.values, ref.min(1).values, atol=1e-10 * (1 + best.abs().max()))


@pytest.mark.parametrize(
    "config, bound",
    [
        # bounds: about 2.5x the measured mean gaps (0.015, 0.0075, 0.011, 0.195, 0.058, 0.066,
        # 0.0005); seeded, so they guard against regressions rather than noise
        (TTGOConfig(k=8, tail=1), 0.04),
        (TTGOConfig(k=8, tail=1, diverse=False), 0.02),
        (TTGOConfig(k=8, tail=1, score_tol=0.0), 0.04),
        (TTGOConfig(k=8, tail=1, transform="square"), 0.03),
        (TTGOConfig(k=8, tail=1, transform="shift"), 0.5),
        (TTGOConfig(k=8, tail=1, transform="bound"), 0.15),
        (TTGOConfig(k=8, tail=1, method="sample", alpha=4.0), 0.17),
        (TTGOConfig(k=8, tail=64), 0.002),
    ],
)
def test_moderate_k_gap_is_small(config, bound):
    """Mean optimality gap, relative to (max - mean) over actions, on rank-8 TTs with
    3 action axes of 12 x 10 x 6 nodes (720 actions, beams of 8)."""
    gaps = []
    for seed in range(3):
        g = torch.Generator().manual_seed(100 + seed)
        tt = random_tt(X_SIZES + [12, 10, 6], X_KINDS + ["u", "p", "d"], 8, g)
        x = random_points(tt.grid[:3], 60, g)
        ref = brute_force(tt, x)
        best, mean = ref.max(1).values, ref.mean(1)
        res = argmax(tt, x, config)
        _check_consistent(tt, x, res)
        gap = (best - res.values) / (best - mean)
        assert bool((gap > -1e-9).all())  # never better than brute force: values are exact
        gaps.append(gap)
    gap = torch.cat(gaps)
    print(
        f"{config.method}/{config.transform}/tail={config.tail}: mean gap {gap.mean():.4f}, "
        f"max {gap.max():.3f}, exact {(gap < 1e-9).double().mean():.2f}"
    )
    assert gap.mean() <= bound


@pytest.mark.parametrize("seed", range(4))
def test_rank_one_exact_with_k1(seed):
    g = torch.Generator().manual_seed(seed)
    tt = random_tt(X_SIZES + [9, 7, 5, 4], X_KINDS + ["u", "d", "p", "u"], 1, g)
    x = random_points(tt.grid[:3], 30, g)
    best = brute_force(tt, x).max(1).values
    # Interval bounds are exact for rank 1 whatever the signs.
    res = argmax(tt, x, TTGOConfig(k=1, tail=1, transform="bound"))
    assert torch.allclose(res.values, best, atol=1e-12, rtol=0)
    # For a non-negative rank-1 TT every marginal transform ranks prefixes exactly.
    tt_pos = random_tt(X_SIZES + [9, 7, 5, 4], X_KINDS + ["u", "d", "p", "u"], 1, g, nonneg=True)
    # Its own points: its discrete state axis has other values than tt's.
    x = random_points(tt_pos.grid[:3], 30, g)
    best = brute_force(tt_pos, x).max(1).values
    for transform in ("square", "shift", "bound"):
        res = argmax(tt_pos, x, TTGOConfig(k=1, tail=1, transform=transform))
        assert torch.allclose(res.values, best, atol=1e-12, rtol=0), transform


@pytest.mark.parametrize("method", ["beam", "sample"])
def test_refinement_never_worse_and_coordinatewise_optimal(method):
    g = torch.Generator().manual_seed(7)
    sizes = [11, 9, 3, 8]
    tt = random_tt(X_SIZES + sizes, X_KINDS + ["u", "p", "d", "n"], 6, g)
    x = random_points(tt.grid[:3], 80, g)
    base = TTGOConfig(k=2, tail=1, method=method)
    plain = argmax(tt, x, base)
    ref = prepare(tt, 3, TTGOConfig(k=2, tail=1, method=method, refine=5))
    refined = argmax(ref, x)
    _check_consistent(tt, x, refined)
    assert bool((refined.values >= plain.values).all())
    assert bool((refined.values > plain.values + 1e-9).any())  # it does something here
    # a bounded (windowed) search is never worse either
    win = argmax(tt, x, TTGOConfig(k=2, tail=1, method=method, refine=5, refine_window=1))
    _check_consistent(tt, x, win)
    assert bool((win.values >= plain.values).all())
    moved = (win.indices - plain.indices).abs()
    assert bool((win.values > plain.values + 1e-9).any()) and int(moved.max()) >= 1
    assert torch.equal(refined.indices[:, 2], plain.indices[:, 2])  # discrete axis stays
    # No single continuous coordinate change improves the result (after enough sweeps).
    full = brute_force(tt, x).reshape(-1, *sizes)
    rows = torch.arange(len(x))
    i = refined.indices
    for j in (0, 1, 3):
        sl = [rows] + [i[:, a] if a != j else slice(None) for a in range(4)]
        line = full[tuple(sl)] if j == 0 else full[tuple(sl)]
        line = line.reshape(len(x), -1)
        assert bool((line.max(1).values <= refined.values + 1e-10).all())


def test_determinism_and_chunking():
    g = torch.Generator().manual_seed(8)
    tt = random_tt(X_SIZES + [10, 8, 6], X_KINDS + ["u", "u", "d"], 5, g)
    x = random_points(tt.grid[:3], 300, g)
    cfg = TTGOConfig(method="sample", k=4, tail=1, seed=3)
    a, b = argmax(tt, x, cfg), argmax(tt, x, cfg)
    assert torch.equal(a.indices, b.indices) and torch.equal(a.values, b.values)
    beam = TTGOConfig(k=4, tail=1)
    whole = argmax(tt, x, beam)
    chunked = argmax(tt, x, TTGOConfig(k=4, tail=1, max_batch=7))
    assert torch.equal(whole.indices, chunked.indices)
    assert torch.allclose(whole.values, chunked.values, atol=1e-12, rtol=0)
    single = torch.stack([argmax(tt, x[i : i + 1], beam).values[0] for i in range(0, 300, 37)])
    assert torch.allclose(single, whole.values[::37], atol=1e-12, rtol=0)


def test_exact_preset_outside_grid_clamps_and_float32():
    g = torch.Generator().manual_seed(9)
    tt = random_tt(X_SIZES + [7, 5], X_KINDS + ["u", "d"], 4, g)
    x = random_points(tt.grid[:3], 50, g, margin=0.5)
    lo, hi = tt.grid.axes[0].lo, tt.grid.axes[0].hi
    xc = x.clone()
    xc[:, 0] = xc[:, 0].clamp(lo, hi)
    a, b = argmax(tt, x, EXACT), argmax(tt, xc, EXACT)
    assert torch.equal(a.indices, b.indices)
    assert torch.allclose(a.values, brute_force(tt, xc).max(1).values, atol=1e-12)
    tt32 = tt.to(dtype=torch.float32)
    r32 = argmax(tt32, x, EXACT)
    assert r32.values.dtype == torch.float32 and r32.actions.dtype == torch.float32
    assert r32.indices.dtype == torch.long
    ref32 = brute_force(tt32, x).max(1).values
    assert torch.allclose(r32.values, ref32, atol=1e-4 * ref32.abs().max())


def test_unconditioned_and_guaranteed_shift():
    g = torch.Generator().manual_seed(11)
    tt = random_tt([5, 4, 6], ["u", "d", "p"], 3, g)
    full = dense(tt).reshape(1, -1)
    res = argmax(tt, None, TTGOConfig(k=20, tail=1))
    assert res.indices.shape == (1, 3) and torch.allclose(res.values, full.max(1).values)
    # shift_sigmas = sqrt(#actions) makes lb a true lower bound: every score is a mean of
    # squares of non-negative numbers, so even k = 1 stays a valid (if weaker) search.
    sig = math.sqrt(full.shape[1])
    res = argmax(tt, None, TTGOConfig(k=20, tail=1, shift_sigmas=sig))
    assert torch.allclose(res.values, full.max(1).values)
    from ttdp.optim._search import _lower_bound

    prep = prepare(tt, 0, TTGOConfig(shift_sigmas=sig))
    lb = _lower_bound(prep.search, torch.ones(1, 1, dtype=torch.float64))
    assert float(lb) <= float(full.min()) + 1e-12


def test_bad_input_raises_named_error():
    g = torch.Generator().manual_seed(10)
    tt = random_tt(X_SIZES + [4, 3], X_KINDS + ["u", "d"], 2, g)
    prep = prepare(tt, 3)
    with pytest.raises(TTGOError, match=r"given.*\(N, 3\)"):
        argmax(prep, torch.zeros(2, 4, dtype=torch.float64))
    with pytest.raises(TTGOError, match="non-finite"):
        argmax(prep, torch.tensor([[0.0, float("nan"), 0.0]], dtype=torch.float64))
    with pytest.raises(TTGOError, match="given"):
        argmax(tt, torch.zeros(2, 5, dtype=torch.float64))  # nothing left to optimize
    with pytest.raises(TTGOError, match="config.k"):
        TTGOConfig(k=0)
    with pytest.raises(TTGOError, match="config.method"):
        TTGOConfig(method="greedy")
    with pytest.raises(TTGOError, match="config.alpha"):
        TTGOConfig(alpha=0.0)
    with pytest.raises(TTGOError, match="config"):
        argmax(prep, torch.zeros(1, 3, dtype=torch.float64), TTGOConfig(k=3))
    with pytest.raises(TTGOError, match="argmax"):
        argmin(prep, torch.zeros(1, 3, dtype=torch.float64))
    with pytest.raises(TTGOError, match="n_given"):
        prepare(tt, 5)
    bad = tt.clone()
    bad.cores[4][0, 1, 0] = float("nan")
    with pytest.raises(TTGOError, match="core 4"):
        prepare(bad, 3)
    empty = argmax(prep, torch.empty(0, 3, dtype=torch.float64))
    assert empty.actions.shape == (0, 2) and empty.values.shape == (0,)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu():
    g = torch.Generator().manual_seed(12)
    tt = random_tt(X_SIZES + [12, 10, 6], X_KINDS + ["u", "p", "d"], 6, g)
    x = random_points(tt.grid[:3], 500, g)
    for cfg in (TTGOConfig(k=4, tail=1, refine=2), TTGOConfig(k=4, tail=1, method="sample")):
        cpu = argmax(tt, x, cfg)
        gpu = argmax(tt.to(device="cuda"), x.cuda(), cfg)
        assert gpu.values.device.type == "cuda"
        if cfg.method == "beam":
            assert torch.equal(cpu.indices, gpu.indices.cpu())
            assert torch.allclose(cpu.values, gpu.values.cpu(), atol=1e-10)
        ev = eval_points(tt, torch.cat([x, gpu.actions.cpu()], 1))
        assert torch.allclose(ev, gpu.values.cpu(), atol=1e-10)
