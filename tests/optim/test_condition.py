"""Conditioning: left vectors reproduce eval_points; the fast locate reproduces Grid.locate."""

from __future__ import annotations

import pytest
import torch
from ttgo_reference import all_indices, random_points, random_tt

from ttdp.optim import TTGOError, condition
from ttdp.optim.condition import GivenPlan
from ttdp.tt import eval_points
from ttdp.tt.kernels import SliceTable, select_mv

KINDS = ["u", "p", "n", "d", "u"]
SIZES = [7, 6, 5, 4, 9]


def _suffix_values(cond, yidx):
    """F(x_i, y_j) for all i, j from the conditioned left vectors (plain contraction)."""
    v = cond.left.unsqueeze(1).expand(-1, yidx.shape[0], -1)
    for j, c in enumerate(cond.cores):
        v = torch.einsum("nma,amb->nmb", v, c[:, yidx[:, j], :])
    return v[..., 0]


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("n", [5, 200])  # below / above the sparse-kernel threshold
def test_left_vectors_match_eval_points(dtype, n):
    g = torch.Generator().manual_seed(1)
    tt = random_tt(SIZES + [3, 4], KINDS + ["d", "u"], 4, g, dtype=dtype)
    x = random_points(tt.grid[:5], n, g, margin=0.2)  # some states outside the grid: clamped
    cond = condition(tt, x)
    assert cond.left.shape == (n, 4) and cond.left.dtype == dtype
    yidx = all_indices((3, 4))
    got = _suffix_values(cond, yidx)
    yv = tt.grid[5:].values(yidx)
    pts = torch.cat([x.repeat_interleave(len(yidx), 0), yv.repeat(n, 1)], 1).to(dtype)
    ref = eval_points(tt, pts).reshape(n, -1)
    tol = 1e-10 if dtype == torch.float64 else 2e-4
    assert torch.allclose(got, ref, atol=tol * ref.abs().max(), rtol=0)


def test_locate_matches_grid_locate():
    g = torch.Generator().manual_seed(2)
    tt = random_tt(SIZES + [3], KINDS + ["u"], 2, g)
    grid = tt.grid[:5]
    x = random_points(grid, 500, g, margin=0.3)
    # exact nodes and the ends, where floor/clamp decisions matter
    x[:5, 0] = torch.tensor(grid.axes[0].nodes[:5])
    x[5, 0], x[6, 1] = grid.axes[0].hi, grid.axes[1].nodes[-1]
    plan = GivenPlan(tt, 5)
    i0, w = plan.locate(x)
    r0, r1, rw = grid.locate(x)
    # the same interpolation: compare the implied (node, weight) pairs per column
    for j, a in enumerate(grid.axes):
        nodes = a.node_tensor()
        if a.is_discrete:
            assert torch.equal(i0[:, j], r0[:, j]) and bool((w[:, j] == 0).all())
            continue
        nxt = (i0[:, j] + 1) % a.n
        mine = torch.stack([i0[:, j], nxt], 1)
        ref = torch.stack([r0[:, j], r1[:, j]], 1)
        # Identical except a node hit exactly may be reported as (i, w=1) or (i+1, w=0).
        f = torch.randn(a.n, dtype=torch.float64, generator=g)
        val = torch.lerp(f[mine[:, 0]], f[mine[:, 1]], w[:, j])
        rval = torch.lerp(f[ref[:, 0]], f[ref[:, 1]], rw[:, j])
        assert torch.allclose(val, rval, atol=1e-12), a
        assert nodes.shape[0] == a.n


def test_select_mv_both_paths_and_wrap():
    g = torch.Generator().manual_seed(3)
    core = torch.randn(5, 6, 3, generator=g, dtype=torch.float64)
    nxt = (torch.arange(6) + 1) % 6  # periodic wrap 5 -> 0
    table = SliceTable(core, nxt)
    for b in (4, 100):
        v = torch.randn(b, 5, generator=g, dtype=torch.float64)
        i = torch.randint(0, 6, (b,), generator=g)
        w = torch.rand(b, generator=g, dtype=torch.float64)
        a, b_ = core[:, i].permute(1, 0, 2), core[:, nxt[i]].permute(1, 0, 2)
        slices = torch.lerp(a, b_, w[:, None, None])
        ref = torch.einsum("br,brs->bs", v, slices)
        assert torch.allclose(select_mv(v, table, i, w), ref, atol=1e-13)
        ref0 = torch.einsum("br,brs->bs", v, core[:, i].permute(1, 0, 2))
        assert torch.allclose(select_mv(v, table, i), ref0, atol=1e-13)


def test_condition_bad_input():
    g = torch.Generator().manual_seed(4)
    tt = random_tt([4, 5, 3], ["u", "d", "u"], 2, g)
    with pytest.raises(TTGOError, match="given"):
        condition(tt, torch.zeros(3, 3, dtype=torch.float64))  # nothing left to condition on
    with pytest.raises(TTGOError, match="non-finite"):
        condition(tt, torch.tensor([[float("nan"), 0.0]], dtype=torch.float64))
    with pytest.raises(TTGOError, match="floating"):
        condition(tt, torch.zeros(2, 2, dtype=torch.long))
    with pytest.raises(TTGOError, match="outside the grid"):
        condition(tt, torch.tensor([[5.0, tt.grid.axes[1].nodes[0]]]), out_of_range="raise")
    with pytest.raises(TTGOError, match="discrete choices"):
        condition(tt, torch.tensor([[0.0, 123.0]], dtype=torch.float64), out_of_range="raise")
    out = condition(tt, torch.empty(0, 2, dtype=torch.float64))
    assert out.left.shape == (0, tt.ranks[2])
