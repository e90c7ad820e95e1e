"""Unconditioned global max/min against the dense tensor."""

from __future__ import annotations

import pytest
import torch
from ttgo_reference import dense, random_tt

from ttdp.optim import GLOBAL, TTGOConfig, global_max, global_min
from ttdp.tt import TT


@pytest.mark.parametrize(
    "sizes, kinds, rank",
    [
        ([5], ["u"], 1),
        ([7, 4], ["u", "d"], 3),
        ([6, 5, 4, 3], ["p", "u", "d", "n"], 5),
        ([10, 9, 8, 7, 6], ["u", "d", "u", "p", "u"], 4),  # beam over the first axis
        ([20, 20, 20, 20], ["u", "u", "p", "d"], 6),  # beam over two axes (400 = 20 * 20 <= k)
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_global_equals_dense(sizes, kinds, rank, seed):
    g = torch.Generator().manual_seed(seed)
    tt = random_tt(sizes, kinds, rank, g)
    full = dense(tt)
    hi, lo = global_max(tt), global_min(tt)
    assert torch.allclose(hi.value, full.max(), atol=1e-12, rtol=0)
    assert torch.allclose(lo.value, full.min(), atol=1e-12, rtol=0)
    for res in (hi, lo):
        assert res.index.shape == (len(sizes),) and res.index.dtype == torch.long
        assert torch.allclose(full[tuple(res.index)], res.value, atol=1e-12)
        assert torch.equal(res.point, tt.grid.values(res.index[None])[0])


def test_global_without_grid_and_heuristic_regime():
    g = torch.Generator().manual_seed(5)
    tt = random_tt([30, 30, 30, 30], ["u"] * 4, 8, g)
    bare = TT(tt.cores, None)
    full = dense(tt)
    res = global_max(bare)  # 900 head assignments > k = 512: a heuristic, values still exact
    assert torch.equal(res.point, res.index.to(tt.dtype))
    assert torch.allclose(full[tuple(res.index)], res.value, atol=1e-12)
    assert res.value <= full.max() + 1e-12
    spread = full.max() - full.mean()
    print(f"global max gap {(full.max() - res.value) / spread:.2e} of (max - mean)")
    assert (full.max() - res.value) / spread < 0.05
    # a wide enough beam makes it exact
    wide = global_max(bare, TTGOConfig(k=900, tail=GLOBAL.tail))
    assert torch.allclose(wide.value, full.max(), atol=1e-12, rtol=0)
