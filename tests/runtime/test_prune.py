"""The one-state path's exact pruned enumeration (ttdp/runtime/_prune.py) gives the brute-force
argmax over the action grid: against a dense evaluation of the TT at every action node, on a TT
that is smooth in the actions (where it prunes) and on a random one (where it cannot), float64
and float32, with exact ties, a constant and a zero TT, the domain constraint and the ONNX
export; and the cost model's choice. The same for the batch path's pruned search (one call
for many states)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from rt_helpers import reference_actions

from ttdp.dp import Solution, SolverConfig
from ttdp.runtime import PolicyRuntime, _prune, export_onnx
from ttdp.runtime._prune import Pruner, PruneTables, block_ids, block_rows, eigenbasis
from ttdp.runtime.cost import batch_prune_wins
from ttdp.tt import TT, Axis, Grid

STATE_ORDER = (1, 0, 2)
ACTION_ORDER = (1, 0, 2)  # the TT holds (w, u, mode)


def grids(dyadic: bool = False) -> tuple[Grid, Grid]:
    """Natural-order grids; the action grid is the paper's size (50 x 50 x 4). ``dyadic``:
    state nodes exact in float32 too."""
    x = [-1.0, -0.5, -0.25, 0.25, 1.0] if dyadic else [-1.0, -0.6, -0.1, 0.3, 1.0]
    th = [-4.0, -1.0, 0.5, 2.0] if dyadic else [-math.pi, -1.0, 0.5, 2.0]
    state = Grid.of(
        Axis.from_nodes(x, name="x"),
        Axis.from_nodes(th, name="th", period=8.0 if dyadic else 2 * math.pi),
        Axis.discrete([1.0, 0.0, 2.0], name="mode"),
    )
    action = Grid.of(Axis.uniform(0.0, 1.0, 50, name="u"), Axis.uniform(-1.0, 1.0, 50, name="w"),
                     Axis.discrete([0.0, 1.0, 2.0, 3.0], name="c"))
    return state, action


def _smooth(r0: int, n: int, r1: int, g: torch.Generator) -> torch.Tensor:
    t = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
    phi = torch.stack([torch.cos(math.pi * f * t) / (1 + f) ** 2 for f in range(4)])
    coef = torch.randn(r0, 4, r1, generator=g, dtype=torch.float64)
    return torch.einsum("afb,fn->anb", coef, phi)


def make_solution(kind: str, seed: int = 0, rank: int = 20) -> Solution:
    """``kind``: "smooth" (action cores smooth along the continuous action axes), "random"
    (iid Gaussian cores), "ties" (small-integer cores whose action slices repeat in pairs of
    nodes: exact ties), "constant" (every action scores the same) or "zero"."""
    sg, ag = grids(dyadic=kind == "ties")
    axes = tuple(sg.axes[i] for i in STATE_ORDER) + tuple(ag.axes[i] for i in ACTION_ORDER)
    g = torch.Generator().manual_seed(seed)
    rk = [1] + [rank] * (len(axes) - 1) + [1]
    cores = []
    for k, ax in enumerate(axes):
        shape = (rk[k], ax.n, rk[k + 1])
        if kind == "ties":
            c = torch.randint(-2, 3, shape, generator=g).to(torch.float64)
            if k >= sg.d and not ax.is_discrete:
                c = c[:, (torch.arange(ax.n) // 2) * 2]  # nodes 2i and 2i + 1 alike
        elif kind == "smooth" and k >= sg.d and not ax.is_discrete:
            c = _smooth(*shape, g)
        elif kind in ("constant", "zero") and k >= sg.d:
            c = torch.ones(shape, dtype=torch.float64)
        else:
            c = torch.randn(shape, generator=g, dtype=torch.float64)
        cores.append(c * (0.0 if kind == "zero" and k == 0 else 1.0))
    tt_grid = Grid(axes)
    v_grid = Grid(axes[: sg.d])
    V = TT([torch.ones(1, n, 1, dtype=torch.float64) for n in v_grid.shape], v_grid)
    problem = {"name": f"prune-{kind}", "state_grid": sg.to_dict(), "action_grid": ag.to_dict(),
               "state_order": list(STATE_ORDER), "action_order": list(ACTION_ORDER)}
    return Solution(V=V, A=TT(cores, tt_grid), problem=problem, fingerprint=kind,
                    config=SolverConfig())


def states(n: int, seed: int, on_nodes: bool = False) -> torch.Tensor:
    """Random states in natural order (a little beyond the grid: clamped / wrapped by the
    lookup); ``on_nodes``: at the nodes of the dyadic grid (exact arithmetic for integer
    cores)."""
    sg, _ = grids(dyadic=on_nodes)
    g = torch.Generator().manual_seed(seed)
    if on_nodes:
        cols = [torch.tensor(a.nodes, dtype=torch.float64)[torch.randint(a.n, (n,), generator=g)]
                for a in sg.axes]
        return torch.stack(cols, 1)
    u = torch.rand(n, 3, generator=g, dtype=torch.float64)
    mode = torch.tensor([1.0, 0.0, 2.0], dtype=torch.float64)[torch.randint(3, (n,), generator=g)]
    return torch.stack([-1.2 + 2.4 * u[:, 0], -7.0 + 14.0 * u[:, 1], mode], 1)


def one_by_one(rt: PolicyRuntime, x: torch.Tensor) -> np.ndarray:
    return np.stack([rt.act(s.numpy()) for s in x])


def _flat_index(rt: PolicyRuntime, acts: np.ndarray) -> np.ndarray:
    table = rt.action_table.numpy().astype(acts.dtype)
    pos = {tuple(row): i for i, row in enumerate(table.tolist())}
    return np.array([pos[tuple(a)] for a in acts.tolist()])


@pytest.fixture(scope="module", params=["smooth", "random"])
def case(request):
    sol = make_solution(request.param, seed=3)
    pruned = PolicyRuntime.from_solution(sol, search="pruned")
    return request.param, sol, pruned


def test_pruned_equals_dense_reference_float64(case):
    kind, sol, rt = case
    x = states(300, seed=1)
    got = one_by_one(rt, x)
    assert rt.search_plan(torch.float64)["search"] == "pruned"
    assert rt._single_path(torch.float64).pruner is not None
    np.testing.assert_array_equal(got, reference_actions(sol, x))
    plan = rt.search_plan(torch.float64)
    if kind == "smooth":  # it prunes: a small share of the 10,000 actions is scored exactly
        assert plan["mean_candidates"] < 500 and plan["mean_kept_blocks"] < 50
    else:  # little to prune on a random TT, still exact
        assert plan["mean_kept_blocks"] > 300  # of 400


def test_pruned_float32_equals_full_float32_except_near_ties(case):
    _, sol, rt = case
    full = PolicyRuntime.from_solution(sol, search="full")
    x = states(300, seed=2)
    got = one_by_one(rt, x.float())
    want = one_by_one(full, x.float())
    assert got.dtype == np.float32
    assert rt._single_path(torch.float32).pruner is not None
    assert full._single_path(torch.float32).pruner is None
    ref = reference_actions(sol, x)
    s = full.scores(x)  # float64 scores of every action
    for acts in (got, want):
        idx = torch.from_numpy(_flat_index(full, acts))
        gap = s.max(1).values - s.gather(1, idx[:, None])[:, 0]
        # float32 may resolve scores closer than its round-off differently, nothing else
        assert bool((gap <= 1e-4 * s.abs().max(1).values).all())
    assert (got != want).any(1).sum() <= 3
    assert (got != ref.astype(np.float32)).any(1).sum() <= 3


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_exact_ties_give_the_first_action(dtype):
    """Integer cores at grid nodes: every score is exact, actions 2i and 2i + 1 of the
    continuous action axes tie; the first (lowest flat index) wins, as in numpy.argmax."""
    sol = make_solution("ties", seed=5, rank=4)
    rt = PolicyRuntime.from_solution(sol, search="pruned")
    x = states(200, seed=3, on_nodes=True)
    got = one_by_one(rt, x.to(dtype))
    np.testing.assert_array_equal(got, reference_actions(sol, x).astype(got.dtype))
    # the TT's (w, u) nodes of the winners are even: the first of each tied pair
    _, ag = grids()
    for col in (0, 1):
        nodes = np.asarray(ag.axes[col].nodes, dtype=np.float32 if dtype == torch.float32
                           else np.float64)
        pos = np.searchsorted(nodes, got[:, col])
        assert np.all(pos % 2 == 0)


@pytest.mark.parametrize("kind", ["constant", "zero"])
def test_all_actions_tied(kind):
    """Every action scores the same (zero: the bounds' margin is zero too): the first action
    of the grid, with no NaN on the way."""
    sol = make_solution(kind, seed=6, rank=3)
    rt = PolicyRuntime.from_solution(sol, search="pruned")
    x = states(20, seed=4)
    want = reference_actions(sol, x)
    assert np.all(want == want[0])
    for dtype in (torch.float64, torch.float32):
        got = one_by_one(rt, x.to(dtype))
        np.testing.assert_array_equal(got, want.astype(got.dtype))
        np.testing.assert_array_equal(got[0], rt.action_table[0].numpy().astype(got.dtype))


def test_pruner_on_near_ties():
    """The pruner alone, on a smooth matrix with a few dominant columns: pairs 1e-7 .. 1e-13
    apart and an exact tie, with vectors steered at them. Float64 equals numpy's argmax of
    ``v @ M`` wherever float64 can tell the scores apart; the tie goes to the first column."""
    g = np.random.default_rng(7)
    r, n = 20, 60
    t = np.linspace(0.0, 1.0, n)
    phi = np.stack([np.cos(np.pi * f * t) for f in range(5)])  # (5, n)
    mat = np.einsum("rf,fn,m->rnm", g.standard_normal((r, 5)), phi, np.ones(4)).reshape(r, -1)
    mat += 0.01 * g.standard_normal(mat.shape)
    big = 3 * np.linalg.norm(mat, axis=0).max()
    dirs = np.linalg.qr(g.standard_normal((r, 5)))[0].T  # 5 orthonormal directions
    pairs = ((10, 1e-7), (50, 1e-9), (90, 1e-11), (130, 1e-13))
    for (j, eps), d in zip(pairs, dirs, strict=False):
        mat[:, j] = big * d
        mat[:, j + 1] = mat[:, j] * (1 + eps)
    mat[:, 17] = mat[:, 200] = big * dirs[4]  # exact tie: 17 wins
    ids = block_ids((n, 4), (False, True))
    basis = eigenbasis(mat)
    pr = Pruner(PruneTables(mat, basis[:, :6], ids), block_rows(mat, ids, np.float64))
    v = g.standard_normal((3000, r))
    for k, d in enumerate(dirs):
        v[k::6] = d + 1e-3 * g.standard_normal((len(v[k::6]), r))
    s = v @ mat
    want = s.argmax(1)
    got = np.array([pr.best(row) for row in v])
    diff = got != want
    rows = np.arange(len(v))
    assert np.all(np.abs(s[rows, got] - s[rows, want])[diff] <= 1e-13 * np.abs(s).max(1)[diff])
    assert (got == 17).sum() > 400 and (got == 200).sum() == 0
    assert np.isin(got, [11, 51, 91]).sum() > 1000  # near-ties resolved in float64
    # float32 rows: the argmax of the float32 scores up to float32 round-off
    pr32 = Pruner(pr.t, block_rows(mat, ids, np.float32))
    got32 = np.array([pr32.best(row) for row in v.astype(np.float32)])
    gap = s.max(1) - s[rows, got32]
    assert np.all(gap <= 1e-5 * np.abs(s).max(1)) and (got32 == 200).sum() == 0
    # the batch form: the same answer as one call per row, ties and near-ties included
    np.testing.assert_array_equal(pr.best_many(v), got)
    np.testing.assert_array_equal(pr32.best_many(v.astype(np.float32)), got32)
    np.testing.assert_array_equal(np.concatenate([pr.best_many(v[i : i + 64])
                                                  for i in range(0, len(v), 64)]), got)
    for bad in (v[0], v[:, :-1], v.astype(np.float32)):
        with pytest.raises(ValueError, match="argument 'v'"):
            pr.best_many(bad)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_batch_pruned_equals_the_one_state_answers(case, dtype):
    """The CPU batch path with the pruned search (Pruner.best_many, in chunks) gives what the
    one-state path gives state by state: the dense reference in float64."""
    kind, sol, rt = case
    x = states(400, seed=11).to(dtype)
    got = rt.act(x).numpy()
    assert rt.batch_plan(dtype)["search"] == "pruned"
    assert rt._cpu[dtype].pruner is not None and not rt._cpu[dtype].merged
    np.testing.assert_array_equal(got, one_by_one(rt, x))
    if dtype == torch.float64:
        np.testing.assert_array_equal(got, reference_actions(sol, x))
    plan = rt._cpu[dtype]
    plan.prune_chunk = 64  # several chunks: the same
    np.testing.assert_array_equal(rt.act(x).numpy(), got)
    # states keeping more than max_kept blocks take the full product: none, some, all
    orig, seen = plan.pruner.best_many, []

    def spy(v, max_kept=None):
        out = orig(v, max_kept)
        seen.append((int((out < 0).sum()), len(out)))
        return out

    plan.pruner.best_many = spy
    try:
        for max_kept, share in ((None, "none"), (16 if kind == "smooth" else 398, "some"),
                                (0, "all")):
            plan.max_kept, seen[:] = max_kept, []
            np.testing.assert_array_equal(rt.act(x).numpy(), got)
            heavy, total = (sum(c) for c in zip(*seen, strict=True))
            assert {"none": heavy == 0, "some": 0 < heavy < total,
                    "all": heavy == total}[share], (max_kept, heavy, total)
    finally:
        del plan.pruner.best_many


def test_batch_pruned_splits_a_batch_that_keeps_many_blocks(monkeypatch):
    """Above the gathered-element budget a batch is split in halves (down to one state):
    the same answers, on the random TT that keeps most blocks."""
    sol = make_solution("random", seed=3)
    rt = PolicyRuntime.from_solution(sol, search="pruned")
    x = states(64, seed=13)
    want = rt.act(x).numpy()
    rt._cpu[torch.float64].max_kept = None  # every state through the pruned search
    monkeypatch.setattr(_prune, "PAIR_BUDGET", 1000)
    calls = []
    orig = Pruner._candidates
    monkeypatch.setattr(Pruner, "_candidates",
                        lambda self, v, *a: calls.append(len(v)) or orig(self, v, *a))
    np.testing.assert_array_equal(rt.act(x).numpy(), want)
    assert min(calls) == 1 and max(calls) == 64


@pytest.mark.parametrize("kind", ["ties", "constant", "zero"])
def test_batch_pruned_ties(kind):
    sol = make_solution(kind, seed=5, rank=4 if kind == "ties" else 3)
    rt = PolicyRuntime.from_solution(sol, search="pruned")
    x = states(200, seed=3, on_nodes=kind == "ties")
    want = reference_actions(sol, x)
    for dtype in (torch.float64, torch.float32):
        got = rt.act(x.to(dtype)).numpy()
        assert rt.batch_plan(dtype)["search"] == "pruned"
        np.testing.assert_array_equal(got, want.astype(got.dtype))


def test_batch_cost_model():
    """The batch path prunes where few blocks survive (the counts of the ``paper`` preset's
    policy: 5 of 400 blocks, 19 candidates), not where many do (an earlier rank-102 policy, and
    the smooth and random test TTs, whose pruned batch was measured slower); ``full`` never,
    ``pruned`` always; ``describe`` reports both dtypes."""
    assert batch_prune_wins(400, 25, 16, 53, 5.1, 19.0, 10_000)[0]
    assert not batch_prune_wins(400, 25, 32, 102, 46.1, 240.0, 10_000)[0]
    smooth = PolicyRuntime.from_solution(make_solution("smooth", seed=3))
    rand = PolicyRuntime.from_solution(make_solution("random", seed=3))
    for rt in (smooth, rand):
        plan = rt.batch_plan(torch.float64)
        assert plan["search"] == "full" and "predicted" in plan["reason"], plan
    assert set(smooth.describe()["batch_search"]) == {"float64", "float32"}
    full = PolicyRuntime.from_solution(make_solution("smooth", seed=3), search="full")
    assert full.batch_plan(torch.float32)["search"] == "full"
    forced = PolicyRuntime.from_solution(make_solution("smooth", seed=3), search="pruned")
    assert forced.batch_plan(torch.float32)["search"] == "pruned"
    x = states(300, seed=12)
    assert torch.equal(smooth.act(x), full.act(x)) and torch.equal(forced.act(x), full.act(x))
    assert smooth._cpu[torch.float64].pruner is None
    assert forced._cpu[torch.float64].pruner is not None


def test_block_ids_cover_every_action():
    for sizes, disc in (((50, 50, 4), (False, False, True)), ((7, 3), (False, False)),
                        ((12,), (False,)), ((2, 9, 5), (True, False, False))):
        ids = block_ids(sizes, disc)
        assert ids.dtype == np.int64
        assert set(ids.ravel().tolist()) == set(range(math.prod(sizes)))
        # a block spans neighbouring nodes: at most TILE - 1 apart on every axis
        sub = np.stack(np.unravel_index(ids, sizes), -1)  # (G, b, m)
        spread = sub.max(1) - sub.min(1)
        assert np.all(spread <= 4) and np.all(spread[..., list(disc)] == 0)


def test_cost_model_prunes_the_smooth_tt_only():
    smooth = PolicyRuntime.from_solution(make_solution("smooth", seed=3))
    rand = PolicyRuntime.from_solution(make_solution("random", seed=3))
    ps, pr = smooth.search_plan(torch.float64), rand.search_plan(torch.float64)
    assert ps["search"] == "pruned" and pr["search"] == "full", (ps, pr)
    assert ps["predicted_seconds"]["pruned"] < ps["predicted_seconds"]["full"]
    assert pr["predicted_seconds"]["pruned"] > pr["predicted_seconds"]["full"]
    assert "predicted" in ps["reason"] and "predicted" in pr["reason"]
    assert rand.search_plan(torch.float32)["search"] == "full"
    assert rand._single_path(torch.float64).pruner is None
    assert smooth._single_path(torch.float64).pruner is not None
    desc = smooth.describe()["one_state_search"]
    assert desc["float64"] == ps and set(desc) == {"float64", "float32"}
    small = PolicyRuntime.from_solution(make_solution("smooth", seed=3, rank=2))
    assert small.search_plan()["search"] == "full" and "cheap" in small.search_plan()["reason"]
    with pytest.raises(ValueError, match="argument 'search'"):
        PolicyRuntime.from_solution(make_solution("smooth"), search="fast")


def test_domain_constraint_still_enforced():
    """With ``admissible`` the runtime keeps the best admissible action (here: no action
    with u > 0.5 in mode 0), the brute-force answer over the admissible nodes."""
    sol = make_solution("smooth", seed=8)

    def admissible(s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return ~((a[:, 0] > 0.5) & (s[:, 2] == 0.0))

    rt = PolicyRuntime.from_solution(sol, search="pruned", admissible=admissible)
    assert rt.domain_enforced
    x = states(200, seed=5)
    full = PolicyRuntime.from_solution(sol, search="full")
    s = full.scores(x)
    ok = admissible(x.repeat_interleave(s.shape[1], 0), full.action_table.repeat(len(x), 1))
    want = full.action_table[s.masked_fill(~ok.view(len(x), -1), -math.inf).argmax(1)]
    assert torch.equal(rt.act(x), want)
    assert torch.equal(torch.stack([rt.act(r) for r in x[:50]]), want[:50])
    assert bool((x[:, 2] == 0.0).any()) and not bool(torch.equal(want, full.act(x)))


def test_onnx_export_unaffected_by_the_search(tmp_path):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    sol = make_solution("smooth", seed=9)
    rt = PolicyRuntime.from_solution(sol, search="pruned")
    f = tmp_path / "p.onnx"
    export_onnx(rt, f, dtype=torch.float64)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(f), opts, providers=["CPUExecutionProvider"])
    x = states(200, seed=6)
    acts, _ = sess.run(None, {"states": x.numpy()})
    np.testing.assert_array_equal(acts, one_by_one(rt, x))
    assert rt._single_path(torch.float64).pruner is not None
