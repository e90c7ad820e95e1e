"""Warm-started cross (ttdp/tt/warm.py): each rule, on real crosses, with the starts it passes on
recorded by wrapping the cross it calls."""

from __future__ import annotations

import pytest
import torch

import ttdp.tt.warm as warm_mod
from ttdp.tt import TT, Axis, CrossConfig, Grid, cross
from ttdp.tt.warm import WarmConfig, warm_cross


def _grid() -> Grid:
    return Grid.of(*(Axis.uniform(-1.0, 1.0, 12, name=f"x{k}") for k in range(4)))


def _f(x: torch.Tensor) -> torch.Tensor:
    return torch.exp(-(x**2).sum(1)) + 0.3 * torch.sin(x[:, 0] + 2 * x[:, 2])


def _g(x: torch.Tensor) -> torch.Tensor:
    return 1.01 * _f(x + 0.02)


@pytest.fixture
def starts(monkeypatch):
    seen: list[TT | None] = []

    def spy(fn, grid, config=None, *, start=None, **kw):
        seen.append(start)
        return cross(fn, grid, config, start=start, **kw)

    monkeypatch.setattr(warm_mod, "cross", spy)
    return seen


CFG = CrossConfig(eps=1e-4, max_rank=12, max_sweeps=10)


def test_a_zero_start_runs_cold(starts):
    zero = TT([torch.zeros(1, n, 1, dtype=torch.float64) for n in _grid().shape], _grid())
    res = warm_cross(_f, _grid(), CFG, zero)
    assert starts == [None] and res.result.info.warm is None and not res.retried


def test_disabled_warm_start_runs_cold(starts):
    t1 = cross(_f, _grid(), CFG).tt
    warm_cross(_g, _grid(), CFG, t1, WarmConfig(enabled=False))
    assert starts == [None]


def _h(x: torch.Tensor) -> torch.Tensor:  # ranks about 8 on this grid
    return 1.0 / (1.0 + (x**2).sum(1)) + torch.sin(3 * x[:, 0] * x[:, 3])


def test_a_start_above_the_rank_fraction_is_truncated(starts):
    t1 = cross(_h, _grid(), CFG).tt
    assert t1.max_rank > 3
    res = warm_cross(lambda x: 1.01 * _h(x), _grid(), CFG, t1, WarmConfig(rank_fraction=0.25))
    assert starts[0] is not None and starts[0].max_rank <= int(0.25 * CFG.max_rank)
    # the truncated start is the SVD rounding of the old iterate, not the old cores
    assert starts[0].max_rank < t1.max_rank
    assert res.result.info.warm is not None


def test_a_misleading_start_is_redone_cold_and_the_better_kept(starts):
    t1 = cross(_f, _grid(), CFG).tt
    warm_only = cross(_g, _grid(), CFG, start=t1)
    cold_only = cross(_g, _grid(), CFG)
    # a retry factor this small calls every warm result misleading
    res = warm_cross(_g, _grid(), CFG, t1, WarmConfig(retry_factor=1e-12))
    assert res.retried and len(starts) == 2 and starts[1] is None
    assert res.evaluations == warm_only.info.evaluations + cold_only.info.evaluations
    assert res.result.info.error == min(warm_only.info.error, cold_only.info.error)


def test_a_good_warm_start_is_kept_without_retry(starts):
    t1 = cross(_f, _grid(), CFG).tt
    res = warm_cross(_g, _grid(), CFG, t1)
    assert len(starts) == 1 and not res.retried
    assert res.result.info.error <= WarmConfig().retry_factor * CFG.eps


def test_bad_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="rank_fraction"):
        WarmConfig(rank_fraction=0.0)
    with pytest.raises(ValueError, match="retry_factor"):
        WarmConfig(retry_factor=-1.0)
    with pytest.raises(TypeError, match="config"):
        warm_cross(_f, _grid(), {"eps": 1e-3}, None)
