"""TT-Cross must not report convergence on sparse error that its validation set did not see.

The function is ``max(0, 1 - |x|_1 / 1.5)`` on a 4-D grid of 30 nodes per axis (a pyramid:
kinks along the faces of a cross-polytope, the kind of non-smoothness of value functions
near a goal). Its cross becomes exact wherever it is positive, but keeps errors of up to a
third of the function's RMS on a small part of the zero region, next to the kink. A validation
set of 100 points misses them on every seed tried: with it as the only judge the cross reports
``converged`` at a validation error of 1e-14 and a true error of several times eps. The truth
is measured on 100,000 independent points.
"""

from __future__ import annotations

import math

import pytest
import torch

from ttdp.tt import Axis, Grid, cross, eval_indices
from ttdp.tt._cross_valid import error_bound
from ttdp.tt.cross import StopReason

GRID = Grid.of(*[Axis.uniform(-1.0, 1.0, 30, name=f"x{k}") for k in range(4)])
EPS = 1e-3
SEEDS = range(6)
SMALL = dict(n_validation=100, slice_factor=None)  # a small validation set, no slice test


def _pyramid(x: torch.Tensor) -> torch.Tensor:
    return torch.clamp(1 - x.abs().sum(1) / 1.5, min=0)


def _true_error(tt) -> float:
    idx = GRID.random_indices(100_000, torch.Generator().manual_seed(5))
    y = _pyramid(GRID.values(idx))
    return float(torch.linalg.vector_norm(eval_indices(tt, idx) - y) / torch.linalg.vector_norm(y))


def test_validation_alone_reports_false_convergence():
    # the failure mode being guarded against (n_check=0: the validation set alone decides)
    false = 0
    for seed in SEEDS:
        tt, info = cross(_pyramid, GRID, eps=EPS, seed=seed, n_check=0, **SMALL)
        false += info.stop_reason is StopReason.CONVERGED and _true_error(tt) > 2 * EPS
    assert false >= 4


@pytest.mark.parametrize("seed", SEEDS)
def test_cross_does_not_report_convergence_on_unseen_sparse_error(seed: int) -> None:
    tt, info = cross(_pyramid, GRID, eps=EPS, seed=seed, **SMALL)
    err = _true_error(tt)
    if info.stop_reason is StopReason.CONVERGED:
        # the check's margin: its bound may exceed eps by check_margin (1.25)
        assert err <= 1.25 * EPS, (err, info)
        assert info.checks >= 1 and info.check_error <= EPS
    else:
        assert info.stop_reason is not None


def test_error_bound_against_direct_formula():
    g = torch.Generator().manual_seed(0)
    y = torch.randn(400, generator=g, dtype=torch.float64)
    diff = 1e-3 * torch.randn(400, generator=g, dtype=torch.float64)
    est, bound = error_bound(diff, y)
    r = float((diff**2).sum() / (y**2).sum())
    w = diff**2 - r * y**2
    se = math.sqrt(float((w**2).sum()) * 400 / 399) / float((y**2).sum())
    assert math.isclose(est, math.sqrt(r), rel_tol=1e-12)
    assert math.isclose(bound, math.sqrt(r + 2 * se), rel_tol=1e-12)
    # the same error carried by one point: same estimate, a much wider bound
    one = torch.zeros(400, dtype=torch.float64)
    one[7] = float(torch.linalg.vector_norm(diff))
    est1, bound1 = error_bound(one, y)
    assert math.isclose(est1, est, rel_tol=1e-12) and bound1 > 1.4 * bound
    assert error_bound(torch.zeros(3), torch.zeros(3)) == (0.0, 0.0)
    assert error_bound(torch.ones(3), torch.zeros(3), scale=2.0)[0] == 0.5


def test_check_options():
    f = lambda x: x.sum(1) + 2.0  # noqa: E731
    for bad in (dict(n_check=-1), dict(check_share=0.0), dict(check_margin=0.9)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            cross(f, GRID, **bad)
    # a budget that cannot pay for the check: never "converged"
    tt, info = cross(_pyramid, GRID, eps=EPS, seed=0, max_evaluations=40_000, **SMALL)
    assert info.stop_reason in (StopReason.UNCONFIRMED, StopReason.MAX_EVALUATIONS)
