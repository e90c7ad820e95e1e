"""TT-Cross against dense references: exact recovery, ranks, caching, errors, warm start."""

from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdp.tt import (
    TT,
    Axis,
    CrossConfig,
    CrossInfo,
    Grid,
    StopReason,
    cross,
    eval_indices,
    rand,
)


def _dense(tt: TT) -> torch.Tensor:
    """Dense tensor by plain contraction (reference independent of ttdp.tt.ops)."""
    out = tt.cores[0][0]  # (n0, r1)
    for c in tt.cores[1:]:
        out = torch.einsum("...a,anb->...nb", out, c)
    return out[..., 0]


def _all_indices(shape) -> torch.Tensor:
    grids = torch.meshgrid(*[torch.arange(n) for n in shape], indexing="ij")
    return torch.stack([g.reshape(-1) for g in grids], 1)


def _uniform_grid(d: int, n: int, lo: float = -1.0, hi: float = 1.0) -> Grid:
    return Grid.of(*[Axis.uniform(lo, hi, n, name=f"x{k}") for k in range(d)])


class Recorder:
    """Wraps fn; keeps every batch it was called with."""

    def __init__(self, fn):
        self.fn = fn
        self.batches: list[torch.Tensor] = []

    def __call__(self, x):
        self.batches.append(x.clone())
        return self.fn(x)

    @property
    def points(self) -> torch.Tensor:
        return torch.cat(self.batches)


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(torch.linalg.vector_norm(a - b) / torch.linalg.vector_norm(b))


# ----- exact recovery -------------------------------------------------------------------------
def test_exact_recovery_of_random_tt_dense():
    g = torch.Generator().manual_seed(0)
    shape = (6, 7, 5, 8, 6)
    ref = rand(shape, [2, 3, 3, 2], generator=g)
    grid = Grid.of(*[Axis.uniform(0.0, 1.0, n) for n in shape])
    rec = Recorder(lambda idx: eval_indices(ref, idx))
    tt, info = cross(rec, grid, eps=1e-12, inputs="indices", max_rank=10)
    assert isinstance(info, CrossInfo)
    assert info.stop_reason is StopReason.CONVERGED
    assert tt.grid == grid and tt.dtype == torch.float64
    dense, want = _dense(tt), _dense(ref)
    assert float((dense - want).abs().max()) < 1e-10 * float(want.abs().max())
    assert tt.ranks == (1, 2, 3, 3, 2, 1)  # recompressed to the true ranks
    # every point evaluated once, and far fewer than the whole grid
    pts = rec.points
    assert torch.unique(pts, dim=0).shape[0] == pts.shape[0] == info.evaluations
    assert info.evaluations < math.prod(shape) // 4


@settings(max_examples=6, deadline=None)
@given(
    shape=st.lists(st.integers(2, 6), min_size=2, max_size=5),
    rank=st.integers(1, 3),
    seed=st.integers(0, 1000),
)
def test_exact_recovery_property(shape, rank, seed):
    g = torch.Generator().manual_seed(seed)
    ref = rand(shape, rank, generator=g)
    grid = Grid.of(*[Axis.discrete(list(range(n))) for n in shape])
    tt, info = cross(lambda i: eval_indices(ref, i), grid, eps=1e-12, inputs="indices", seed=seed)
    want = _dense(ref)
    assert float((_dense(tt) - want).abs().max()) < 1e-9 * max(1.0, float(want.abs().max()))
    assert info.evaluations <= math.prod(shape) + 1000


# ----- known ranks ----------------------------------------------------------------------------
def test_sum_of_univariate_functions_has_rank_two():
    grid = _uniform_grid(6, 30)
    fn = lambda x: sum(torch.sin((k + 1) * x[:, k]) + x[:, k] ** 2 for k in range(6))  # noqa: E731
    tt, info = cross(fn, grid, eps=1e-10)
    assert max(tt.ranks) == 2
    idx = grid.random_indices(5000, torch.Generator().manual_seed(1))
    torch.testing.assert_close(eval_indices(tt, idx), fn(grid.values(idx)), atol=1e-10, rtol=0)


def test_separable_product_has_rank_one():
    grid = _uniform_grid(5, 25, 0.0, 1.0)
    fn = lambda x: torch.prod(1.0 + x * torch.arange(1, 6, dtype=x.dtype), dim=1)  # noqa: E731
    tt, info = cross(fn, grid, eps=1e-10)
    assert tt.ranks == (1,) * 6
    idx = grid.random_indices(5000, torch.Generator().manual_seed(2))
    torch.testing.assert_close(eval_indices(tt, idx), fn(grid.values(idx)), rtol=1e-10, atol=0)


def test_mixed_discrete_and_continuous_axes():
    grid = Grid.of(
        Axis.uniform(-0.5, 0.5, 21, name="x"),
        Axis.uniform(-math.pi, math.pi, 24, name="th", periodic=True),
        Axis.discrete([0.0, 1.0, 2.0], name="mode"),
        Axis.discrete([-1.0, 1.0], name="dir"),
    )
    seen = []

    def fn(p):
        seen.append(p)
        x, th, mode, sgn = p.unbind(1)
        return torch.cos(th + x) * (1.0 + 0.3 * mode) + 0.1 * sgn * mode**2

    tt, info = cross(fn, grid, eps=1e-8)
    pts = torch.cat(seen)
    assert set(pts[:, 2].unique().tolist()) <= {0.0, 1.0, 2.0}  # discrete axes carry values
    assert set(pts[:, 3].unique().tolist()) <= {-1.0, 1.0}
    idx = _all_indices(grid.shape)
    want = fn(grid.values(idx))
    assert _rel(eval_indices(tt, idx), want) < 1e-7
    assert info.error < 1e-8


def test_single_node_axes():
    # a one-value axis between two others would tie the two bond ranks to each other
    grid = Grid.of(
        Axis.discrete([2.0]),
        Axis.uniform(0.0, 1.0, 9),
        Axis.discrete([5.0]),
        Axis.uniform(0.0, 1.0, 8),
        Axis.discrete([1.0]),
    )

    def fn(x):
        return torch.cos(x[:, 1] + x[:, 3]) * x[:, 0] + x[:, 2] * x[:, 4] * x[:, 1]

    rec = Recorder(fn)
    tt, info = cross(rec, grid, eps=1e-12)
    assert info.stop_reason is StopReason.CONVERGED and tt.grid == grid
    pts = rec.points
    assert bool((pts[:, 0] == 2.0).all() & (pts[:, 2] == 5.0).all() & (pts[:, 4] == 1.0).all())
    idx = _all_indices(grid.shape)
    torch.testing.assert_close(eval_indices(tt, idx), fn(grid.values(idx)), atol=1e-12, rtol=0)
    # warm start on such a grid, and a grid of single nodes only
    tt2, info2 = cross(lambda x: 1.5 * fn(x), grid, eps=1e-12, start=tt)
    assert info2.warm == "sets"
    torch.testing.assert_close(eval_indices(tt2, idx), 1.5 * fn(grid.values(idx)))
    one = Grid.of(Axis.discrete([3.0]), Axis.discrete([4.0]))
    tt3, info3 = cross(lambda x: x.prod(1), one)
    assert info3.evaluations == 1 and float(_dense(tt3).reshape(())) == 12.0


def test_accuracy_on_held_out_points_matches_eps():
    grid = _uniform_grid(5, 40, -2.0, 2.0)

    def fn(x):
        return torch.exp(-(x**2).sum(1) / 4) * torch.cos(x.sum(1)) + 1.0 / (3 + x[:, 0] * x[:, 1])

    for eps in (1e-3, 1e-5):
        tt, info = cross(fn, grid, eps=eps)
        idx = grid.random_indices(4000, torch.Generator().manual_seed(99))
        assert _rel(eval_indices(tt, idx), fn(grid.values(idx))) < 3 * eps
        assert info.error <= eps


# ----- evaluation bookkeeping -------------------------------------------------------------------
def test_no_duplicate_evaluations_and_max_batch():
    grid = _uniform_grid(6, 20)
    fn = lambda x: 1.0 / (1.0 + (x**2).sum(1))  # noqa: E731
    rec = Recorder(fn)
    tt, info = cross(rec, grid, eps=1e-5, max_batch=300)
    assert all(b.shape[0] <= 300 for b in rec.batches)
    assert info.fn_calls == len(rec.batches)
    pts = rec.points
    assert torch.unique(pts, dim=0).shape[0] == pts.shape[0] == info.evaluations
    assert info.requests >= info.evaluations
    # the batch size does not change the result
    tt2, info2 = cross(fn, grid, eps=1e-5, max_batch=10**6)
    assert info2.evaluations == info.evaluations
    assert all(torch.equal(a, b) for a, b in zip(tt.cores, tt2.cores, strict=True))


def test_huge_grid_uses_hashed_cache_without_duplicates():
    # 1000**7 points do not fit int64 linear indices
    grid = _uniform_grid(7, 1000)
    fn = lambda x: torch.cos(x).sum(1) + 3.0  # noqa: E731
    rec = Recorder(fn)
    tt, info = cross(rec, grid, eps=1e-9, n_validation=300)
    pts = rec.points
    assert torch.unique(pts, dim=0).shape[0] == pts.shape[0] == info.evaluations
    idx = grid.random_indices(500, torch.Generator().manual_seed(3))
    torch.testing.assert_close(eval_indices(tt, idx), fn(grid.values(idx)), atol=1e-9, rtol=0)


def test_max_evaluations_budget():
    grid = _uniform_grid(6, 30)
    fn = lambda x: torch.sqrt(1e-2 + (x**2).sum(1))  # noqa: E731
    tt, info = cross(fn, grid, eps=1e-9, max_evaluations=6000)
    assert info.stop_reason is StopReason.MAX_EVALUATIONS
    assert info.evaluations <= 6000
    assert bool(torch.isfinite(torch.cat([c.reshape(-1) for c in tt.cores])).all())


def test_budget_smaller_than_validation_set():
    grid = _uniform_grid(3, 10)
    tt, info = cross(lambda x: x.sum(1), grid, max_evaluations=10)
    assert info.stop_reason is StopReason.MAX_EVALUATIONS and info.evaluations == 0
    assert info.error == math.inf and tt.shape == grid.shape


@pytest.mark.parametrize("huge", [False, True])
def test_point_cache_against_dict(huge):
    from ttdp.tt._cross_eval import PointCache

    shape = (1000,) * 7 if huge else (7, 9, 11)
    cache = PointCache(shape, torch.device("cpu"), torch.float64)
    assert cache.exact is not huge
    g = torch.Generator().manual_seed(11)
    ref: dict[tuple, float] = {}
    for _ in range(40):
        idx = torch.stack([torch.randint(0, n, (60,), generator=g) for n in shape], 1)
        keys = cache.keys(idx)
        uk, inv = torch.unique(keys, dim=0, return_inverse=True)
        first = torch.empty(uk.shape[0], dtype=torch.long).scatter_(0, inv, torch.arange(60))
        rows = idx[first]
        found, vals = cache.lookup(uk)
        for r, f, v in zip(rows.tolist(), found.tolist(), vals.tolist(), strict=True):
            assert f == (tuple(r) in ref)
            if f:
                assert v == ref[tuple(r)]
        miss = ~found
        new = torch.randn(int(miss.sum()), generator=g, dtype=torch.float64)
        cache.insert(uk[miss], new)
        for r, v in zip(rows[miss].tolist(), new.tolist(), strict=True):
            ref[tuple(r)] = v
    assert cache.size == len(ref)


# ----- errors -----------------------------------------------------------------------------------
def test_nan_raises_naming_the_point():
    grid = Grid.of(Axis.uniform(0.0, 1.0, 11), Axis.discrete([5.0, 7.0]), Axis.uniform(0, 2, 3))

    def fn(p):
        out = p.sum(1)
        bad = (p[:, 0] > 0.55) & (p[:, 0] < 0.65) & (p[:, 1] == 7.0)
        return torch.where(bad, torch.nan, out)

    with pytest.raises(ValueError, match=r"nan at the point \[0\.6000*\d*, 7\.0, "):
        cross(fn, grid, n_validation=2000)


def test_wrong_output_shape_raises():
    grid = _uniform_grid(3, 5)
    with pytest.raises(ValueError, match=r"'fn'.*shape"):
        cross(lambda x: x.sum(1, keepdim=True), grid)
    with pytest.raises(ValueError, match=r"'fn'.*shape"):
        cross(lambda x: x.sum(), grid)


def test_bad_arguments():
    grid = _uniform_grid(3, 5)
    fn = lambda x: x.sum(1)  # noqa: E731
    with pytest.raises(TypeError, match="max_rnak"):
        cross(fn, grid, max_rnak=3)
    with pytest.raises(ValueError, match="'eps'"):
        cross(fn, grid, eps=-1.0)
    with pytest.raises(ValueError, match="'start'"):
        cross(fn, grid, start=rand((5, 5), 2))
    with pytest.raises(TypeError, match="'grid'"):
        cross(fn, (5, 5, 5))
    with pytest.raises(ValueError, match="'inputs'"):
        CrossConfig(inputs="values")


# ----- zero trap, constants -------------------------------------------------------------------
def test_zero_function_gives_zero_tt():
    grid = _uniform_grid(4, 10)
    tt, info = cross(lambda x: torch.zeros(x.shape[0], dtype=x.dtype), grid)
    dense = _dense(tt)
    assert bool(torch.isfinite(dense).all()) and float(dense.abs().max()) == 0.0
    assert info.error == 0.0 and info.stop_reason is StopReason.CONVERGED


def test_constant_function_is_exact():
    grid = _uniform_grid(4, 10)
    tt, info = cross(lambda x: torch.full((x.shape[0],), -2.5, dtype=x.dtype), grid)
    torch.testing.assert_close(_dense(tt), torch.full((10,) * 4, -2.5, dtype=torch.float64))


def test_zero_trap_function_flat_almost_everywhere():
    # zero on ~98% of the grid, a bump elsewhere: random starts see mostly zeros
    grid = _uniform_grid(4, 20)
    fn = lambda x: torch.clamp(1.0 - 4.0 * ((x - 0.3) ** 2).sum(1), min=0.0) ** 2  # noqa: E731
    idx = grid.random_indices(100_000, torch.Generator().manual_seed(8))
    want = fn(grid.values(idx))
    assert float((want > 0).double().mean()) < 0.03
    tt, info = cross(fn, grid, eps=1e-4, max_sweeps=40)
    assert float(eval_indices(tt, idx).abs().max()) > 0.5
    # 1,000 validation points hold only a few points of the bump, so the guarantee is loose
    assert _rel(eval_indices(tt, idx), want) < 5e-3


# ----- options ----------------------------------------------------------------------------------
def test_float32_path():
    grid = _uniform_grid(5, 20)
    seen = []

    def fn(x):
        seen.append(x.dtype)
        return torch.exp(-(x.sum(1) ** 2))

    tt, info = cross(fn, grid, eps=1e-4, dtype=torch.float32)
    assert tt.dtype == torch.float32 and set(seen) == {torch.float32}
    idx = grid.random_indices(5000, torch.Generator().manual_seed(4))
    want = fn(grid.values(idx, dtype=torch.float64).float()).double()
    assert _rel(eval_indices(tt, idx).double(), want) < 1e-3


def test_inputs_indices():
    grid = Grid.of(*[Axis.uniform(0.0, 1.0, n) for n in (4, 9, 6)])
    seen = []

    def fn(i):
        seen.append(i.dtype)
        return (i[:, 0] + 1.0) * (i[:, 1] - 2.0) + i[:, 2].double() ** 2

    tt, _ = cross(fn, grid, inputs="indices", eps=1e-12)
    assert set(seen) == {torch.long}
    idx = _all_indices(grid.shape)
    torch.testing.assert_close(eval_indices(tt, idx), fn(idx), atol=1e-10, rtol=0)


def test_callback_can_stop_and_sees_progress():
    grid = _uniform_grid(6, 30)
    fn = lambda x: torch.sqrt(0.1 + (x**2).sum(1))  # noqa: E731
    infos = []

    def cb(info):
        infos.append(info)
        return info.sweeps >= 2

    tt, info = cross(fn, grid, eps=1e-12, callback=cb)
    assert info.stop_reason is StopReason.CALLBACK
    assert info.sweeps == 2 and [i.sweeps for i in infos] == [0, 1, 2]
    assert all(i.stop_reason is None for i in infos)
    assert [i.evaluations for i in infos] == sorted(i.evaluations for i in infos)


def test_max_sweeps_and_max_rank():
    grid = _uniform_grid(6, 30)
    fn = lambda x: torch.sqrt(0.01 + (x**2).sum(1))  # noqa: E731
    tt, info = cross(fn, grid, eps=1e-12, max_sweeps=1)
    assert info.stop_reason is StopReason.MAX_SWEEPS and info.sweeps == 1
    tt, info = cross(fn, grid, eps=1e-12, max_rank=3, max_sweeps=60)
    assert info.stop_reason is StopReason.MAX_RANK
    assert max(tt.ranks) <= 3


def test_deterministic_with_seed():
    grid = _uniform_grid(5, 25)
    fn = lambda x: torch.sin(x.sum(1)) / (1.5 + x[:, 0])  # noqa: E731
    a, ia = cross(fn, grid, eps=1e-6, seed=7)
    b, ib = cross(fn, grid, eps=1e-6, seed=7)
    assert ia.evaluations == ib.evaluations and ia.history == ib.history
    assert all(torch.equal(x, y) for x, y in zip(a.cores, b.cores, strict=True))
    config = CrossConfig(eps=1e-6, seed=7)
    c, ic = cross(fn, grid, config)
    assert ic.evaluations == ia.evaluations


# ----- warm start -----------------------------------------------------------------------------
def _smooth(x):
    return 1.0 / (1.0 + (x**2).sum(1)) + 0.3 * torch.cos(x[:, 0] + x[:, 2] + x[:, 4])


def test_warm_start_after_a_small_change_is_one_pass():
    # a solver's next iterate: the function moved and rescaled a little (same structure)
    grid = _uniform_grid(6, 30)
    f2 = lambda x: 1.02 * _smooth(x + 0.03)  # noqa: E731
    eps = 1e-4
    t1, i1 = cross(_smooth, grid, eps=eps)
    cold_tt, cold = cross(f2, grid, eps=eps)
    warm_tt, warm = cross(f2, grid, eps=eps, start=t1)
    assert warm.warm == "sets" and warm.stop_reason is StopReason.CONVERGED
    assert warm.sweeps == 0  # one pass over the fibers of the start's index sets
    r, n = t1.ranks, grid.shape
    fibers = sum(r[k] * n[k] * r[k + 1] for k in range(grid.d))
    # + the validation set, which is also the convergence check (no sweep was decided on it)
    assert warm.checks == 1 and warm.evaluations <= fibers + 1000
    assert warm.evaluations < 0.5 * cold.evaluations
    idx = grid.random_indices(3000, torch.Generator().manual_seed(5))
    assert _rel(eval_indices(warm_tt, idx), f2(grid.values(idx))) < 3 * eps
    # unchanged function: the start comes back after the validation set alone
    same_tt, same = cross(_smooth, grid, eps=eps, start=t1)
    assert same.warm == "unchanged" and same.stop_reason is StopReason.CONVERGED
    assert same.evaluations == 1000 and same.checks == 1 and same.check_error <= eps
    assert all(torch.equal(a, b) for a, b in zip(same_tt.cores, t1.cores, strict=True))


def test_warm_start_with_an_added_term():
    grid = _uniform_grid(5, 40)
    g = lambda x: torch.sin(2 * x[:, 1] - x[:, 3]) * x[:, 4]  # noqa: E731
    f2 = lambda x: _smooth(x) + 0.01 * g(x)  # noqa: E731
    eps = 1e-4
    t1, _ = cross(_smooth, grid, eps=eps)
    _, cold = cross(f2, grid, eps=eps)
    idx = grid.random_indices(3000, torch.Generator().manual_seed(6))
    want = f2(grid.values(idx))
    # the added term raises the ranks, so new pivots are needed, but fewer sweeps than cold
    tt, info = cross(f2, grid, eps=eps, start=t1)
    assert info.warm == "sets" and info.stop_reason is StopReason.CONVERGED
    assert info.evaluations < 0.8 * cold.evaluations
    assert _rel(eval_indices(tt, idx), want) < 3 * eps
    capped, _ = cross(f2, grid, eps=eps, start=t1, max_rank=3)
    assert max(capped.ranks) <= 3
    # a zero start carries no pivots: it runs cold
    zero = TT([torch.zeros(1, n, 1, dtype=torch.float64) for n in grid.shape], grid)
    z_tt, z_info = cross(f2, grid, eps=eps, start=zero)
    assert z_info.warm is None and z_info.evaluations == cold.evaluations
