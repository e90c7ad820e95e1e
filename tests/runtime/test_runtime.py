"""PolicyRuntime: exact argmax over the action grid, equal to the brute-force Policy and to an
independent dense NumPy reference, on awkward grids and on a trained pushing policy; single-state
and batch paths, dtypes, NumPy input, the TTGO fallback, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from rt_helpers import PROJECTION, project_torch, random_states, reference_actions, solution

from ttdp.cli import main
from ttdp.deploy import load_policy_file, load_runtime
from ttdp.dp import Policy
from ttdp.optim import EXACT
from ttdp.runs import load_policy, read_run
from ttdp.runtime import (
    PolicyFileError,
    PolicyRuntime,
    config_hash,
    export_solution,
    read_policy_file,
)
from ttdp.runtime.projection import check_projection, project_batch, project_values
from ttdp.systems.pusher_slider import AUTHORS_CODE, PAPER, project, projection_spec


@pytest.fixture(scope="module")
def synth():
    sol = solution()
    return sol, PolicyRuntime.from_solution(sol, projection=PROJECTION)


@pytest.fixture(scope="module")
def pusher_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rt") / "run"
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(out), "--iterations", "3",
               "--eval-every", "0", "--quiet"])
    assert rc == 0
    return out


def pusher_states(n: int, seed: int) -> torch.Tensor:
    """Random pusher states over (and a little beyond) the domain, faces 0..3."""
    g = torch.Generator().manual_seed(seed)
    lo = torch.tensor([-0.6, -0.6, -4.0, -0.12, -0.07, 0.0], dtype=torch.float64)
    hi = torch.tensor([0.6, 0.6, 4.0, 0.0, 0.07, 3.0], dtype=torch.float64)
    x = lo + (hi - lo) * torch.rand(n, 6, generator=g, dtype=torch.float64)
    x[:, 5] = x[:, 5].round()
    return x


def test_synthetic_matches_independent_reference_and_exact_policy(synth):
    sol, rt = synth
    x = random_states(10_000, seed=1)
    ref = reference_actions(sol, x, project_torch)
    batch = rt.act(x)
    assert batch.shape == (10_000, 3) and batch.dtype == torch.float64
    np.testing.assert_array_equal(batch.numpy(), ref)
    exact = Policy(sol, ttgo=EXACT, project=project_torch).act(x)
    assert torch.equal(exact, batch)
    single = np.stack([rt.act(s).numpy() for s in x[:2000]])
    np.testing.assert_array_equal(single, ref[:2000])


def test_scores_equal_the_tt_at_every_action(synth):
    sol, rt = synth
    x = random_states(7, seed=2)
    s = rt.scores(x)  # (7, P)
    pol = Policy(sol, project=project_torch)
    xp = project_torch(x)
    n, p = s.shape
    acts = rt.action_table
    adv = pol.advantage(xp.repeat_interleave(p, 0), acts.repeat(n, 1)).view(n, p)
    torch.testing.assert_close(s, adv, rtol=1e-12, atol=1e-12)


def test_float32_agrees_except_near_ties(synth):
    sol, rt = synth
    x = random_states(2000, seed=3)
    a64, a32 = rt.act(x), rt.act(x.float())
    assert a32.dtype == torch.float32
    diff = (a64.float() != a32).any(1)
    if bool(diff.any()):  # only where the two best actions differ by float32 round-off
        s = rt.scores(x[diff])
        top = s.topk(2, dim=1).values
        assert bool(((top[:, 0] - top[:, 1]) <= 1e-4 * s.abs().max(1).values).all())
    assert int(diff.sum()) <= 20
    one = rt.act(x[0].float())
    assert one.dtype == torch.float32 and torch.equal(one, a32[0])


def test_numpy_and_sequence_inputs(synth):
    _, rt = synth
    x = random_states(5, seed=4)
    want = rt.act(x).numpy()  # 5 states: the batch path
    np.testing.assert_array_equal(rt.act(x[:3]).numpy(), want[:3])  # a few: the scalar path
    np.testing.assert_array_equal(rt.act(x.numpy()), want)
    np.testing.assert_array_equal(rt.act(x[0].tolist()), want[0])
    np.testing.assert_array_equal(rt.act_one(x[1].numpy()), want[1])
    out = rt.act(x[2].numpy())
    out[:] = 99.0  # a fresh copy: the tables are not touched
    np.testing.assert_array_equal(rt.act(x[2].numpy()), want[2])


def test_bad_input_is_refused(synth):
    _, rt = synth
    with pytest.raises(ValueError, match="argument 'states'"):
        rt.act(torch.zeros(3, 5, dtype=torch.float64))
    with pytest.raises(ValueError, match="argument 'state'"):
        rt.act([0.0, float("nan"), 1.0, 0.5])
    with pytest.raises(ValueError, match="argument 'state'"):
        rt.act([0.0, 1.0])
    with pytest.raises(ValueError, match="non-finite"):
        rt.act(torch.tensor([[0.0, math.inf, 1.0, 0.5]], dtype=torch.float64))
    with pytest.raises(TypeError, match="floating"):
        rt.act(torch.zeros(2, 4, dtype=torch.long))
    with pytest.raises(ValueError, match="argument 'method'"):
        PolicyRuntime.from_solution(solution(), method="fast")


def test_ttgo_method_equals_policy_and_is_never_better_than_exact(synth):
    sol, rt = synth
    ttgo = PolicyRuntime.from_solution(sol, projection=PROJECTION, method="ttgo")
    assert ttgo.method == "ttgo" and rt.method == "exact"
    x = random_states(500, seed=5)
    got = ttgo.act(x)
    assert torch.equal(got, Policy(sol, project=project_torch).act(x))
    pol = Policy(sol, project=project_torch)
    xp = project_torch(x)
    gap = pol.advantage(xp, rt.act(x)) - pol.advantage(xp, got)
    assert bool((gap >= -1e-12).all())


def test_projection_spec_is_the_pusher_projection():
    x = pusher_states(5000, seed=6) * torch.tensor([1.5, 1.5, 3.0, 2.0, 2.0, 1.0],
                                                   dtype=torch.float64)
    for params in (PAPER, AUTHORS_CODE):
        proj = check_projection(projection_spec(params), 6)
        want = project(x, params)
        assert torch.equal(project_batch(proj, x), want)
        rows = torch.tensor([project_values(proj, r) for r in x[:500].tolist()],
                            dtype=torch.float64)
        assert torch.equal(rows, want[:500])


@pytest.mark.parametrize("bad", [[{"op": "clamp", "lo": 1.0, "hi": 0.0}], [{"op": "spin"}],
                                 [{"op": "wrap", "lo": 0.0, "period": -1.0}], "clamp"])
def test_bad_projection_is_refused(bad):
    with pytest.raises(ValueError, match="argument 'projection'"):
        check_projection(bad, 1)


def test_pusher_policy_file_matches_exact_policy(pusher_run, tmp_path):
    """The issue's check: 10,000 random states, runtime == Policy.act with the brute-force
    argmax, and the scalar path == the batch path."""
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(pusher_run), "--out", str(f)]) == 0
    rt = PolicyRuntime.load(f)
    pol, _ = load_policy(pusher_run)
    assert rt.meta["config_hash"] == config_hash(pol.solution.config)
    assert rt.meta["problem_fingerprint"] == pol.solution.fingerprint
    x = pusher_states(10_000, seed=7)
    exact = Policy(pol.solution, ttgo=EXACT, project=pol.project).act(x)
    got = rt.act(x)
    assert torch.equal(got, exact)
    single = torch.stack([rt.act(s) for s in x[:3000]])
    assert torch.equal(single, got[:3000])
    ref = reference_actions(pol.solution, x[:1000], pol.project)
    np.testing.assert_array_equal(got[:1000].numpy(), ref)
    # the run's runtime also keeps the block in the domain, as the run's Policy does
    mem, _ = load_runtime(pusher_run)
    adm = Policy(pol.solution, ttgo=EXACT, project=pol.project, admissible=pol.admissible)
    assert torch.equal(mem.act(x[:500]), adm.act(x[:500]))


def edge_states(n: int, seed: int) -> torch.Tensor:
    """Pusher states, the first half within 2 mm of a side of the block domain (corners
    included), the rest anywhere in it (pusher coordinates inside the grid)."""
    x = pusher_states(n, seed)
    x[:, 3] = x[:, 3].clamp(-0.1, -0.065)
    x[:, 4] = x[:, 4].clamp(-0.06, 0.06)
    x[:, :2] = x[:, :2].clamp(-0.5, 0.5)
    g = torch.Generator().manual_seed(seed + 1)
    h = n // 2
    side = torch.randint(0, 4, (h,), generator=g)
    edge = 0.5 - 0.002 * torch.rand(h, generator=g, dtype=torch.float64)
    sx, sy = x[:h, 0], x[:h, 1]
    x[:h, 0] = torch.where(side == 0, edge, torch.where(side == 1, -edge, sx))
    x[:h, 1] = torch.where(side == 2, edge, torch.where(side == 3, -edge, sy))
    corner = torch.rand(h, generator=g) < 0.2  # both coordinates at the edge
    x[:h, 1] = torch.where(corner & (side < 2), torch.sign(sy) * edge, x[:h, 1])
    return x


def test_policy_file_enforces_the_domain_constraint(pusher_run, tmp_path):
    """The exported file, loaded with ttdp.deploy.load_policy_file, equals the in-process
    Policy(..., ttgo=EXACT, admissible=problem.admissible) on 10,000 random states, half of
    them within 2 mm of the domain edge; PolicyRuntime.load alone declares the constraint but
    does not enforce it (and differs there)."""
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(pusher_run), "--out", str(f)]) == 0
    problem = read_run(pusher_run).preset.problem()
    sol = load_policy(pusher_run)[0].solution
    rt = load_policy_file(f)
    assert rt.domain["system"] == "pusher" and rt.domain_enforced
    assert rt.describe()["domain_constraint"] == "enforced"
    x = edge_states(10_000, seed=21)
    want = Policy(sol, ttgo=EXACT, project=problem.project,
                  admissible=problem.admissible).act(x)
    got = rt.act(x)
    assert torch.equal(got, want)
    assert bool(problem.admissible(x, got).all())
    one = torch.stack([rt.act(s) for s in x[:200]])
    assert torch.equal(one, got[:200])
    np.testing.assert_array_equal(rt.act(x[:200].numpy()), got[:200].numpy())
    plain = PolicyRuntime.load(f)
    assert not plain.domain_enforced
    assert plain.describe()["domain_constraint"] == "declared, not enforced"
    free = plain.act(x)
    moved = (free != got).any(dim=1)
    assert bool(moved.any()), "the set-up must hit the constraint"
    assert not bool(problem.admissible(x[moved], free[moved]).any())
    assert torch.equal(free, Policy(sol, ttgo=EXACT, project=problem.project).act(x))
    # the TTGO method enforces it as Policy does with TTGO
    ttgo = PolicyRuntime.load(f, method="ttgo", admissible=problem.admissible)
    xs = x[:3000]
    assert torch.equal(ttgo.act(xs), Policy(sol, project=problem.project,
                                            admissible=problem.admissible).act(xs))


def _with_meta(f, tmp_path, change) -> object:
    import json
    import struct

    raw = f.read_bytes()
    (h,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + h])
    meta = json.loads(header["__metadata__"]["ttdp"])
    change(meta)
    header["__metadata__"]["ttdp"] = json.dumps(meta)
    hb = json.dumps(header).encode()
    g = tmp_path / "changed.ttdp"
    g.write_bytes(struct.pack("<Q", len(hb)) + hb + raw[8 + h :])
    return g


@pytest.mark.parametrize("change", ["system", "params"])
def test_a_domain_entry_that_does_not_rebuild_is_refused(pusher_run, tmp_path, change):
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(pusher_run), "--out", str(f)]) == 0

    def edit(meta):
        if change == "system":
            meta["domain"]["system"] = "cartpole"
        else:
            meta["domain"]["config"]["params"]["s_x_bounds"] = [-0.4, 0.4]

    g = _with_meta(f, tmp_path, edit)
    with pytest.raises(PolicyFileError, match="not a valid ttdp policy file") as e:
        load_policy_file(g)
    assert "\n" not in str(e.value)
    assert PolicyRuntime.load(g).domain is not None  # the runtime alone still reads it


def test_a_policy_file_of_the_first_domain_layout_is_still_enforced(pusher_run, tmp_path):
    """Files exported before the domain entry named the task and its configuration held the
    pushing model's parameters only; they still load with the constraint enforced."""
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(pusher_run), "--out", str(f)]) == 0
    params = read_run(pusher_run).preset.params

    def old_layout(meta):
        meta["domain"] = {"rule": "exits_after_step", "system": "pusher_slider",
                          "params": params.to_dict(), "params_repr": repr(params)}

    g = _with_meta(f, tmp_path, old_layout)
    old, new = load_policy_file(g), load_policy_file(f)
    assert old.domain_enforced and old.domain["system"] == "pusher_slider"
    x = edge_states(3000, seed=5)
    assert torch.equal(old.act(x), new.act(x))


def test_runtime_domain_constraint_equals_policy_and_keeps_the_block_in(pusher_run):
    """Starts a few millimetres from the domain edge: the constrained runtime equals the
    constrained brute-force Policy, never steps out, and differs from the free argmax only
    where that one would step out."""
    pol, _ = load_policy(pusher_run)
    x = pusher_states(4000, seed=11)
    x[:, 3] = x[:, 3].clamp(-0.1, -0.065)
    x[:, 4] = x[:, 4].clamp(-0.06, 0.06)
    side = torch.randint(0, 4, (x.shape[0],), generator=torch.Generator().manual_seed(3))
    edge = 0.5 - 0.002 * torch.rand(x.shape[0], generator=torch.Generator().manual_seed(4))
    x[:, 0] = torch.where(side == 0, edge, torch.where(side == 1, -edge, x[:, 0].clamp(-.5, .5)))
    x[:, 1] = torch.where(side == 2, edge, torch.where(side == 3, -edge, x[:, 1].clamp(-.5, .5)))
    rt, _ = load_runtime(pusher_run)
    got = rt.act(x)
    adm = Policy(pol.solution, ttgo=EXACT, project=pol.project, admissible=pol.admissible)
    assert torch.equal(got, adm.act(x))
    assert bool(pol.admissible(x, got).all())
    free = Policy(pol.solution, ttgo=EXACT, project=pol.project).act(x)
    moved = (got != free).any(dim=1)
    assert bool(moved.any()), "the set-up must hit the constraint"
    assert not bool(pol.admissible(x[moved], free[moved]).any())
    one = torch.stack([rt.act(s) for s in x[:50]])
    assert torch.equal(one, got[:50])
    full, _ = load_runtime(pusher_run, search="full")
    assert full.search == "full" and torch.equal(full.act(x), got)
    with pytest.raises(ValueError, match="argument 'search'"):
        load_runtime(pusher_run, search="fast")


def test_float32_file_and_evaluate_uses_runtime(pusher_run, tmp_path, capsys):
    f = tmp_path / "p32.ttdp"
    assert main(["export", str(pusher_run), "--out", str(f), "--dtype", "float32"]) == 0
    rt = PolicyRuntime.load(f)
    assert rt.cores[0].dtype == torch.float32
    f64 = tmp_path / "p64.ttdp"
    export_solution(load_policy(pusher_run)[0].solution, f64)
    nbytes = [sum(t.numel() * t.element_size() for t in read_policy_file(p).tensors.values())
              for p in (f, f64)]
    assert 2 * nbytes[0] == nbytes[1]
    capsys.readouterr()
    assert main(["evaluate", str(pusher_run), "--episodes", "8", "--json"]) == 0
    assert '"n": 8' in capsys.readouterr().out


def test_cli_onnx_export_runs_in_onnxruntime(pusher_run, tmp_path):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    f = tmp_path / "p.onnx"
    assert main(["export", str(pusher_run), "--out", str(f), "--format", "onnx",
                 "--dtype", "float64"]) == 0
    sess = ort.InferenceSession(str(f), providers=["CPUExecutionProvider"])
    x = pusher_states(3000, seed=10)
    acts, _ = sess.run(None, {"states": x.numpy()})
    rt, _ = load_runtime(pusher_run)
    rt.admissible = None  # the graph holds no model, so no domain constraint: the plain argmax
    assert torch.equal(torch.from_numpy(acts), rt.act(x))


def test_cli_export_errors(pusher_run, tmp_path, capsys):
    assert main(["export", str(tmp_path / "nope"), "--out", str(tmp_path / "p.ttdp")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err


def test_off_grid_discrete_values_are_refused(synth):
    _, rt = synth
    x = random_states(10, seed=2)
    x[3, 2] = 1.5
    with pytest.raises(ValueError, match="column 2"):
        rt.act(x)
    with pytest.raises(ValueError, match="column 2"):
        rt.act(x[3])
    with pytest.raises(ValueError, match="column 2"):
        rt.act(x[3].numpy())


def test_admissible_must_be_callable(synth):
    sol, _ = synth
    with pytest.raises(TypeError, match="admissible"):
        PolicyRuntime.from_solution(sol, projection=PROJECTION, admissible=3)


def test_factored_one_state_path_and_the_torch_batch_path(monkeypatch):
    """The one-state path's factored action side (used on large action grids) and the torch
    batch path (non-CPU devices) give the reference's actions."""
    from ttdp.runtime import runtime as rt_mod
    from ttdp.runtime.projection import project_batch as proj

    sol = solution(seed=5, ranks=(4, 5, 3, 6, 4, 3))
    monkeypatch.setattr(rt_mod, "SINGLE_DENSE_BYTES", 0)
    rt = PolicyRuntime.from_solution(sol, projection=PROJECTION)
    assert rt._single_path(torch.float64).matrix is None  # factored
    x = random_states(1500, seed=12)
    ref = reference_actions(sol, x, project_torch)
    single = np.stack([rt.act(s.numpy()) for s in x])
    np.testing.assert_array_equal(single, ref)
    tab = rt._tables(torch.device("cpu"), torch.float64)
    xp = proj(rt.projection, x)[:, list(rt.state_order)]
    np.testing.assert_array_equal(tab.table[tab.best(xp)].numpy(), ref)
    np.testing.assert_array_equal(rt.act(x).numpy(), ref)


def test_cost_model_picks_the_method():
    from ttdp.runtime.cost import choose, predict

    pred = predict([1, 10, 10, 4, 1], [20, 30, 11, 4], 2, single_elements=1000,
                   batch_macs=2000)
    assert pred["exact_1"] < pred["ttgo_1"]
    assert choose(pred, 440, 2**24)[0] == "exact"
    assert choose(pred, 2**25, 2**24)[0] == "ttgo"
    slow = dict(pred, exact_1=1.0)
    assert choose(slow, 440, 2**24)[0] == "ttgo"
    rt = PolicyRuntime.from_solution(solution())
    assert rt.method == "exact" and "predicted" in rt.describe()["method_reason"]
    assert PolicyRuntime.from_solution(solution(), method="ttgo").method_reason == (
        "method 'ttgo' requested")


def test_float64_screen_finds_the_float64_argmax_among_near_ties():
    """The float64 batch argmax screens in float32 and re-scores the near-best in float64:
    on scores with ties and near-ties (1e-7 .. 1e-12 apart) it equals NumPy's float64 argmax."""
    from ttdp.runtime._cpu import CpuPlan
    from ttdp.tt.grid import Axis, Grid

    g = np.random.default_rng(4)
    r, p = 12, 60
    mat = g.standard_normal((r, p))
    mat[:, 7] = mat[:, 3]  # exact tie: the first index wins
    for j, eps in zip((10, 20, 30, 40), (1e-7, 1e-9, 1e-11, 1e-12), strict=True):
        mat[:, j + 1] = mat[:, j] * (1 + eps)
    grid = Grid.of(Axis.uniform(0.0, 1.0, 3, name="x"))
    core = torch.ones(1, 3, r, dtype=torch.float64)
    plan = CpuPlan([core], grid, torch.from_numpy(mat), torch.float64)
    assert plan.screen
    v = np.abs(g.standard_normal((5000, r)))
    # steer rows toward the tied columns
    v[::4] = mat[:, [3, 10, 20, 30, 40][0]] * 5 + 0.01 * np.abs(g.standard_normal((1250, r)))
    v[1::4] = mat[:, 20] * 5
    v[2::4] = mat[:, 40] * 5
    block = np.empty((v.shape[0], p), dtype=np.float32)
    got = plan._screen(v, 0, mat, block)
    s = v @ mat
    want = s.argmax(1)
    diff = got != want
    # only where float64 itself cannot tell the two apart
    assert np.all(np.abs(s[np.arange(len(v)), got] - s[np.arange(len(v)), want])[diff]
                  <= 1e-13 * np.abs(s).max(1)[diff])
    assert (got == 3).sum() > 100 and (got == 7).sum() == 0  # a tie keeps the first
    assert np.isin(got, [11, 21, 31, 41]).sum() > 100  # near-ties resolved in float64
