"""``ttdp export`` for every task with a policy, not only the pusher: the file loads back to the
in-process exact policy (projection from the task's grid, checked against its ``project``; the
domain constraint of a task with exits rebuilt from the stored configuration)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
import torch

from ttdp.cli import main
from ttdp.deploy import export_run, load_policy_file, load_runtime, runtime_projection
from ttdp.dp import Policy, Problem, SolverConfig
from ttdp.optim import EXACT
from ttdp.runs import load_policy, read_run
from ttdp.runtime import PolicyFileError, PolicyRuntime
from ttdp.systems import Task, register
from ttdp.systems.registry import unregister
from ttdp.systems.rollout import uniform_starts
from ttdp.tt import Axis, Grid


def _states(problem: Problem, n: int, seed: int) -> torch.Tensor:
    """Seeded states over each axis's extent and half a span beyond it (so the projection
    matters), discrete axes on their choices."""
    g = torch.Generator().manual_seed(seed)
    cols = []
    for ax in problem.state_grid.axes:
        if ax.is_discrete:
            cols.append(ax.node_tensor(dtype=torch.float64)[torch.randint(0, ax.n, (n,),
                                                                          generator=g)])
        else:
            span = ax.hi - ax.lo
            cols.append(ax.lo - span / 2 + 2 * span * torch.rand(n, generator=g,
                                                                 dtype=torch.float64))
    return torch.stack(cols, dim=1)


@pytest.fixture(scope="module", params=["pendulum", "point_mass"])
def task_run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / "run"
    assert main(["train", request.param, "--preset", "tiny", "--out", str(out),
                 "--iterations", "3", "--quiet"]) == 0
    return out


def test_export_and_load_equals_the_exact_in_process_policy(task_run, tmp_path, capsys):
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(task_run), "--out", str(f), "--json"]) == 0
    assert '"format": "ttdp"' in capsys.readouterr().out
    run = read_run(task_run)
    problem = run.problem()
    sol = load_policy(task_run)[0].solution
    rt = load_policy_file(f)
    assert rt.domain is None  # these problems have no exits
    x = _states(problem, 5000, seed=3)
    want = Policy(sol, ttgo=EXACT, project=problem.project).act(x)
    assert torch.equal(rt.act(x), want)
    assert torch.equal(PolicyRuntime.load(f).act(x), want)
    assert torch.equal(load_runtime(task_run)[0].act(x), want)
    assert rt.meta["source"]["system"] == run.system and rt.meta["source"]["preset"] == "tiny"


def test_onnx_export_of_a_reference_task(task_run, tmp_path):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    f = tmp_path / "p.onnx"
    rep = export_run(task_run, f, fmt="onnx", dtype=torch.float64)
    assert rep["format"] == "onnx" and f.stat().st_size == rep["bytes"]
    sess = ort.InferenceSession(str(f), providers=["CPUExecutionProvider"])
    problem = read_run(task_run).problem()
    x = _states(problem, 2000, seed=4)
    acts, _ = sess.run(None, {"states": x.numpy()})
    assert torch.equal(torch.from_numpy(acts), load_runtime(task_run)[0].act(x))


# ---- tasks defined here: a domain with exits, and a projection that is no grid clamp ---------
@dataclass(frozen=True)
class EdgeParams:
    dt: float = 0.1
    edge: float = 0.8  # leaving |x| <= edge ends an episode


@dataclass(frozen=True)
class EdgePreset:
    params: EdgeParams = EdgeParams()
    gamma: float = 0.9
    horizon: float = 2.0
    shrink: bool = False  # a projection that is not the grid's clamp
    solver: SolverConfig = field(default_factory=lambda: SolverConfig(
        value=dict(eps=1e-4, max_rank=8), advantage=dict(eps=1e-4, max_rank=8), n_v=2,
        delta_max=0.0, max_iterations=3,
    ))


def _edge_problem(pr: EdgePreset) -> Problem:
    e = pr.params.edge

    def project(s: torch.Tensor) -> torch.Tensor:
        return 0.5 * s.clamp(-1.0, 1.0) if pr.shrink else s.clamp(-1.0, 1.0)

    return Problem(
        name="edge",
        state_grid=Grid.of(Axis.uniform(-1.0, 1.0, 21, name="x")),
        action_grid=Grid.of(Axis.uniform(-1.0, 1.0, 5, name="u")),
        step=lambda s, a: s + pr.params.dt * a,
        # reward pulls toward the edge at +1: only the domain constraint holds the point in
        reward=lambda s, a: -(s[:, 0] - 1.0) ** 2,
        gamma=pr.gamma,
        dt=pr.params.dt,
        project=project,
        params=pr.params,
        exits=lambda s: s[:, 0].abs() > e,
    )


EDGE = Task(
    name="edge_test",
    presets={"tiny": EdgePreset(), "shrink": EdgePreset(shrink=True)},
    default_preset="tiny",
    make_problem=_edge_problem,
    initial_states=lambda pr, which, n, seed: uniform_starts(_edge_problem(pr), n, seed or 0),
    success=lambda traj, params: traj[-1, :, 0].abs() <= params.edge,
    horizon=lambda pr: pr.horizon,
)


@pytest.fixture
def edge():
    register(EDGE)
    yield EDGE
    unregister(EDGE.name)


def test_a_new_task_with_exits_exports_its_domain_constraint(edge, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "edge_test", "--out", str(run), "--quiet"]) == 0
    f = tmp_path / "policy.ttdp"
    assert main(["export", str(run), "--out", str(f)]) == 0
    rt = load_policy_file(f)
    assert rt.domain_enforced and rt.domain["system"] == "edge_test"
    problem = read_run(run).problem()
    sol = load_policy(run)[0].solution
    x = torch.linspace(-1.5, 1.5, 301, dtype=torch.float64)[:, None]
    want = Policy(sol, ttgo=EXACT, project=problem.project, admissible=problem.admissible)
    got = rt.act(x)
    assert torch.equal(got, want.act(x))
    free = PolicyRuntime.load(f).act(x)  # declared, not enforced
    assert bool((free != got).any()), "the set-up must hit the constraint"
    inside = x[:, 0].abs() <= 0.8
    assert bool(problem.admissible(x[inside], got[inside]).all())
    # a domain whose configuration no longer rebuilds the trained problem is refused
    unregister(EDGE.name)
    register(Task(**{**EDGE.__dict__, "make_problem": lambda pr: _edge_problem(
        EdgePreset(params=EdgeParams(edge=0.5)))}))
    with pytest.raises(PolicyFileError, match="does not rebuild"):
        load_policy_file(f)


def test_a_projection_that_is_no_grid_clamp_is_refused_by_name(edge, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "edge_test", "--preset", "shrink", "--out", str(run), "--quiet",
                 "--iterations", "1"]) == 0
    with pytest.raises(ValueError, match="edge_test.*runtime_projection"):
        runtime_projection(read_run(run))
    capsys.readouterr()
    assert main(["export", str(run), "--out", str(tmp_path / "p.ttdp")]) == 1
    err = capsys.readouterr().err
    assert "runtime_projection" in err and err.count("\n") == 1
    assert not (tmp_path / "p.ttdp").exists()
