"""The task contract: every system folder registers one task, and a new task needs nothing above
``ttdp/systems``: the smallest possible one, defined and registered here, trains, evaluates,
simulates and reloads through the same code (CLI included) as the shipped tasks; and the same
task as one new folder ``ttdp/systems/line/`` of a copy of the package, with nothing else
changed, trains, evaluates, simulates and exports from the command line."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pytest
import torch

from ttdp.cli import main
from ttdp.dp import Problem, SolverConfig
from ttdp.runs import RunError, read_run
from ttdp.systems import Task, get_task, register, task_names
from ttdp.systems.registry import unregister
from ttdp.systems.rollout import rollout, uniform_starts
from ttdp.tt import Axis, Grid

SHIPPED = {"pusher", "pendulum", "cartpole", "point_mass", "hybrid_toy"}


@dataclass(frozen=True)
class LineParams:
    dt: float = 0.1


@dataclass(frozen=True)
class LinePreset:
    params: LineParams = LineParams()
    n: int = 21
    gamma: float = 0.9
    horizon: float = 3.0
    solver: SolverConfig = field(default_factory=lambda: SolverConfig(
        value=dict(eps=1e-4, max_rank=8), advantage=dict(eps=1e-4, max_rank=8), n_v=2,
        delta_max=1e-3, max_iterations=3,
    ))


def _problem(pr: LinePreset) -> Problem:
    # x' = x + dt u on [-1, 1], reward -x^2: drive the point to 0
    return Problem(
        name="line",
        state_grid=Grid.of(Axis.uniform(-1.0, 1.0, pr.n, name="x")),
        action_grid=Grid.of(Axis.uniform(-1.0, 1.0, 5, name="u")),
        step=lambda s, a: (s + pr.params.dt * a).clamp(-1.0, 1.0),
        reward=lambda s, a: -s[:, 0] ** 2,
        gamma=pr.gamma,
        dt=pr.params.dt,
        params=pr.params,
    )


def _success(traj: torch.Tensor, params: LineParams) -> torch.Tensor:
    return traj[-1, :, 0].abs() <= 0.15


LINE = Task(
    name="line_test",
    presets={"tiny": LinePreset()},
    default_preset="tiny",
    make_problem=_problem,
    initial_states=lambda pr, which, n, seed: uniform_starts(_problem(pr), n, seed or 0),
    success=_success,
    horizon=lambda pr: pr.horizon,
)


@pytest.fixture
def line_task():
    register(LINE)
    yield LINE
    unregister(LINE.name)


def test_every_shipped_system_registers_one_task():
    assert SHIPPED <= set(task_names())
    for name in SHIPPED:
        task = get_task(name)
        prob = task.make_problem(task.preset())
        x0 = task.initial_states(task.preset(), task.initial_sets[0], 3, None)
        assert x0.shape == (3, prob.n_state) and bool(torch.isfinite(x0).all())
        # seeded: the same set twice
        torch.testing.assert_close(x0, task.initial_states(task.preset(), task.initial_sets[0],
                                                           3, None))


def test_registry_refuses_clashes_and_unknown_names():
    with pytest.raises(ValueError, match="already registered"):
        register(Task(**{**LINE.__dict__, "name": "pendulum"}))
    with pytest.raises(ValueError, match="expected one of"):
        get_task("no_such_task")
    with pytest.raises(ValueError, match="default_preset"):
        Task(**{**LINE.__dict__, "default_preset": "nope"})
    with pytest.raises(ValueError, match="has presets"):
        LINE.preset("quick")


def test_generic_rollout_freezes_an_episode_at_its_exit():
    base = _problem(LinePreset())
    prob = Problem(name="line", state_grid=base.state_grid, action_grid=base.action_grid,
                   step=lambda s, a: s + 0.1 * a, reward=base.reward, gamma=0.9, dt=0.1,
                   exits=lambda s: s[:, 0].abs() > 1.0)
    x0 = torch.tensor([[0.95], [0.0]], dtype=torch.float64)
    ep = rollout(prob, lambda s: torch.ones_like(s), x0, 5)
    assert ep.exit_step.tolist() == [0, -1]
    assert ep.left_domain.tolist() == [True, False]
    assert float(ep.states[-1, 0, 0]) == pytest.approx(0.95)  # frozen at its last inside state
    assert float(ep.states[-1, 1, 0]) == pytest.approx(0.5)


def test_a_task_defined_in_a_test_file_runs_through_the_cli(line_task, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "line_test", "--out", str(run), "--quiet"]) == 0
    info = read_run(run)
    assert info.system == "line_test" and info.preset_name == "tiny"
    d = json.loads((run / "run.json").read_text())
    assert d["system"] == "line_test" and d["version"] == 2
    assert d["config"]["params"] == {"dt": 0.1} and d["config"]["n"] == 21
    nodes = d["problem"]["state_grid"]["axes"][0]["nodes"]
    assert len(nodes) == 21 and nodes[0] == -1.0 and nodes[-1] == 1.0
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 40 and out["success_rate"] > 0.9 and out["preset"] == "tiny"
    png = tmp_path / "ep.png"
    assert main(["simulate", str(run), "--init", "0.8", "--png", str(png), "--json"]) == 0
    ep = json.loads(capsys.readouterr().out)
    assert ep["success"] and abs(ep["final_state"][0]) <= 0.15 and png.stat().st_size > 0
    # the pusher's options and a GIF are refused by name, exit 2
    assert main(["simulate", str(run), "--init", "0.8", "--weight"]) == 2
    assert main(["evaluate", str(run), "--set", "central"]) == 2
    assert main(["train", "line_test", "--preset", "quick", "--out", str(tmp_path / "x")]) == 2


def test_run_json_of_another_version_is_refused_by_name(line_task, tmp_path):
    run = tmp_path / "run"
    assert main(["train", "line_test", "--out", str(run), "--quiet", "--iterations", "1"]) == 0
    d = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**d, "version": 7}))
    with pytest.raises(RunError, match="format version 7"):
        read_run(run)


def test_solver_options_are_generated_listed_and_stored(line_task, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["train", "line_test", "--help"])
    out = capsys.readouterr().out
    for opt in ("--solver.value.eps", "--solver.ttgo.k", "--solver.warm.enabled"):
        assert opt in out
    assert "(default: 0.0001)" in out  # the preset's eps, not SolverConfig's own
    run = tmp_path / "run"
    argv = ["train", "line_test", "--out", str(run), "--quiet", "--solver.value.max_rank", "5",
            "--solver.advantage.eps", "2e-4", "--solver.cache_policy", "false"]
    assert main(argv) == 0
    stored = json.loads((run / "run.json").read_text())["config"]["solver"]
    assert stored["value"]["max_rank"] == 5 and stored["advantage"]["eps"] == 2e-4
    cfg = read_run(run).preset.solver
    assert cfg == SolverConfig.from_dict(stored) and cfg.cache_policy is False
    # bad values exit 2, naming the option
    assert main(["train", "line_test", "--out", str(tmp_path / "x"),
                 "--solver.value.eps", "-1"]) == 2
    assert "--solver.value.eps" in capsys.readouterr().err


def test_a_run_reloads_its_stored_configuration_not_the_code_preset(tmp_path):
    register(LINE)
    try:
        run = tmp_path / "run"
        assert main(["train", "line_test", "--out", str(run), "--quiet"]) == 0
        stored = read_run(run).preset.solver
        retuned = Task(**{**LINE.__dict__, "presets": {"tiny": LinePreset(
            solver=SolverConfig(value={"eps": 0.05}, max_iterations=3))}})
        register(retuned, replace=True)
        assert read_run(run).preset.solver == stored != retuned.preset().solver
    finally:
        unregister(LINE.name)


NEW_SYSTEM = '''"""The smallest task: a point on a line driven to 0."""
from dataclasses import dataclass, field

from ...dp import Problem, SolverConfig
from ...tt import Axis, Grid
from ..registry import register
from ..rollout import grid_task


@dataclass(frozen=True)
class Params:
    dt: float = 0.1


@dataclass(frozen=True)
class Preset:
    params: Params = Params()
    gamma: float = 0.9
    horizon: float = 3.0
    solver: SolverConfig = field(default_factory=lambda: SolverConfig(
        value=dict(eps=1e-4, max_rank=8), advantage=dict(eps=1e-4, max_rank=8), n_v=2,
        delta_max=1e-3, max_iterations=3))


def make_problem(pr):
    return Problem(name="line", state_grid=Grid.of(Axis.uniform(-1.0, 1.0, 21, name="x")),
                   action_grid=Grid.of(Axis.uniform(-1.0, 1.0, 5, name="u")),
                   step=lambda s, a: (s + pr.params.dt * a).clamp(-1.0, 1.0),
                   reward=lambda s, a: -s[:, 0] ** 2, gamma=pr.gamma, dt=pr.params.dt,
                   project=lambda s: s.clamp(-1.0, 1.0), params=pr.params)


TASK = register(grid_task("line", {"tiny": Preset()}, make_problem,
                          lambda traj, p: traj[-1, :, 0].abs() <= 0.15, seed=1,
                          description="a point on a line"))
'''


def test_a_new_system_is_one_folder_and_no_edit_above_systems(tmp_path):
    """A copy of the package plus one folder ``ttdp/systems/line/`` (nothing else changed):
    ``ttdp train line``, ``evaluate``, ``simulate`` and ``export`` run through the generic code,
    in a fresh interpreter that imports the copy."""
    import filecmp
    import os
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import ttdp

    src = Path(ttdp.__file__).parent
    pkg = tmp_path / "pkg" / "ttdp"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "systems" / "line").mkdir()
    (pkg / "systems" / "line" / "__init__.py").write_text(NEW_SYSTEM)
    cmp = filecmp.dircmp(src, pkg, ignore=["__pycache__"])
    assert not cmp.diff_files and not cmp.left_only and not cmp.right_only  # top level as is
    sub = filecmp.dircmp(src / "systems", pkg / "systems", ignore=["__pycache__"])
    assert sub.right_only == ["line"] and not sub.diff_files and not sub.left_only
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "pkg"), OMP_NUM_THREADS="1")
    run = tmp_path / "run"

    def ttdp_cli(*args: str) -> str:
        p = subprocess.run([sys.executable, "-m", "ttdp.cli", *args], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, (args, p.stderr)
        return p.stdout

    ttdp_cli("train", "line", "--out", str(run), "--quiet", "--gamma", "0.9")
    out = json.loads(ttdp_cli("evaluate", str(run), "--episodes", "40", "--json"))
    assert out["n"] == 40 and out["success_rate"] > 0.9
    ep = json.loads(ttdp_cli("simulate", str(run), "--init", "0.8", "--json"))
    assert ep["success"]
    ttdp_cli("export", str(run), "--out", str(tmp_path / "line.ttdp"))
    assert json.loads((run / "run.json").read_text())["system"] == "line"
    assert (tmp_path / "line.ttdp").stat().st_size > 0
    # and the copy was what ran
    p = subprocess.run([sys.executable, "-c", "import ttdp; print(ttdp.__file__)"], env=env,
                       cwd=tmp_path, capture_output=True, text=True)
    assert p.stdout.strip() == str(pkg / "__init__.py")
