"""TT-Cross must not pass as converged while it is wrong on a small slice of the grid.

The reference is a function that differs from a smooth, low-rank base only on the last node of
a 200-node axis (1/200 of the grid: like the contact node of the pusher's ``p_x`` axis). The
error is measured densely on that slice, independently of the cross's own validation set.
"""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.tt import Axis, Grid, cross, eval_indices
from ttdp.tt._cross_run import stratified_indices
from ttdp.tt.cross import StopReason

GRID = Grid.of(
    *[Axis.uniform(-1.0, 1.0, 12, name=f"x{k}") for k in range(4)],
    Axis.uniform(0.0, 1.0, 200, name="c"),
)
EPS = 1e-3
FACTOR = 4.0


def _base(p: torch.Tensor) -> torch.Tensor:
    return torch.exp(-(p[:, :4] ** 2).sum(1) / 2) * (1 + 0.5 * p[:, 4])


def _with_slice(p: torch.Tensor) -> torch.Tensor:
    # +0.6 % of the base's scale, only where c is at its last node: the relative error of
    # ignoring it is about 8e-4 < EPS over the whole grid, but 12 x EPS on the slice
    on = (p[:, 4] >= 1.0 - 1e-12).to(p.dtype)
    return _base(p) + 0.006 * on * (1 + p[:, 0] * p[:, 1])


def _true_slice_error(tt) -> float:
    """RMS error on the whole slice (every one of its 12^4 points), over the RMS of f."""
    idx = torch.cartesian_prod(*[torch.arange(12)] * 4)
    idx = torch.cat([idx, torch.full((idx.shape[0], 1), 199)], 1)
    err = eval_indices(tt, idx) - _with_slice(GRID.values(idx))
    ref = _with_slice(GRID.values(GRID.random_indices(20000, torch.Generator().manual_seed(7))))
    return float(err.pow(2).mean().sqrt() / ref.pow(2).mean().sqrt())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_warm_start_cannot_hide_a_slice(seed: int) -> None:
    # A start that is right everywhere but on the slice passes a global validation test at
    # once; with the slice test the cross must find and fix the slice, or not say converged.
    start = cross(_base, GRID, eps=1e-5, seed=seed).tt
    # (the global test alone: no slice test, and no fresh-point check, which may see it too)
    old = cross(_with_slice, GRID, eps=EPS, seed=seed, start=start, slice_factor=None, n_check=0)
    assert old.info.warm == "unchanged"  # the failure mode being guarded against
    assert _true_slice_error(old.tt) > 2 * FACTOR * EPS

    res = cross(_with_slice, GRID, eps=EPS, seed=seed, start=start, slice_factor=FACTOR)
    assert res.info.warm == "sets"
    if res.info.stop_reason is StopReason.CONVERGED:
        # 1.5: the slice estimate rests on a few validation points per slice
        assert _true_slice_error(res.tt) <= 1.5 * FACTOR * EPS
    assert res.info.slice_error <= FACTOR * EPS or res.info.stop_reason is not StopReason.CONVERGED


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cold_cross_sees_the_slice(seed: int) -> None:
    res = cross(_with_slice, GRID, eps=EPS, seed=seed)
    if res.info.stop_reason is StopReason.CONVERGED:
        assert _true_slice_error(res.tt) <= 1.5 * FACTOR * EPS
        assert res.info.slice_error <= FACTOR * EPS


def test_stratified_indices_cover_every_node() -> None:
    shape = (3, 200, 7, 1)
    idx = stratified_indices(shape, 1000, torch.Generator().manual_seed(0))
    assert idx.shape == (1000, 4)
    for k, n in enumerate(shape):
        counts = torch.bincount(idx[:, k], minlength=n)
        assert counts.numel() == n
        assert int(counts.min()) >= 1000 // n and int(counts.max()) <= math.ceil(1000 / n)


def test_validation_set_grows_to_slice_points() -> None:
    calls = []

    def f(p: torch.Tensor) -> torch.Tensor:
        calls.append(p.shape[0])
        return _base(p)

    res = cross(f, GRID, eps=EPS, seed=0, n_validation=100, slice_points=5, max_sweeps=0)
    assert res.info.evaluations >= 5 * 200
    with pytest.raises(ValueError, match="slice_factor"):
        cross(f, GRID, slice_factor=0.0)
    with pytest.raises(ValueError, match="slice_points"):
        cross(f, GRID, slice_points=0)
