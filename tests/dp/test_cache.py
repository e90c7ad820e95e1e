"""The policy cache: rows computed once per key, returned in request order."""

from __future__ import annotations

import torch

from ttdp.dp._cache import RowCache, flat_index


def test_flat_index_is_c_order():
    shape = (3, 4, 5)
    idx = torch.cartesian_prod(torch.arange(3), torch.arange(4), torch.arange(5))
    assert torch.equal(flat_index(idx, shape), torch.arange(60))


def test_rows_match_direct_computation_and_are_computed_once():
    g = torch.Generator().manual_seed(0)
    table = torch.randn(50, 3, generator=g, dtype=torch.float64)
    cache = RowCache(3, dtype=torch.float64, device=torch.device("cpu"))
    computed = []

    def batch(keys):
        def compute(mask):
            computed.extend(keys[mask].tolist())
            return table[keys[mask]]

        return cache.get_or_compute(keys, compute)

    for _ in range(5):
        keys = torch.randint(0, 50, (40,), generator=g)  # repeats within and across batches
        assert torch.equal(batch(keys), table[keys])
    assert len(computed) == len(set(computed)) == len(cache)
    assert cache.hits + cache.misses == 200 and cache.misses == len(computed)
    assert torch.equal(cache.keys, torch.sort(cache.keys).values)
