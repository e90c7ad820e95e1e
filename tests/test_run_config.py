"""``run.json`` holds the whole resolved configuration: a run reloads and resumes from it alone,
whatever the presets in code say later; old (version 1) files still load; a damaged or foreign
file is one line naming it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import pytest
import torch

from ttdp._config_json import ConfigJSONError, from_json, to_json
from ttdp.cli import main
from ttdp.dp import Problem, Solution, SolverConfig
from ttdp.runs import RunError, load_policy, read_run
from ttdp.systems import Task, get_task, register, task_names
from ttdp.systems.registry import unregister
from ttdp.systems.rollout import uniform_starts
from ttdp.tt import Axis, Grid


@dataclass(frozen=True)
class SlopeParams:
    dt: float = 0.1
    bounds: tuple[float, float] = (-1.0, 1.0)
    weight: float | None = None


@dataclass(frozen=True)
class SlopePreset:
    params: SlopeParams = SlopeParams()
    n: int = 21
    gamma: float = 0.9
    horizon: float = 3.0
    solver: SolverConfig = field(default_factory=lambda: SolverConfig(
        value=dict(eps=1e-4, max_rank=8), advantage=dict(eps=1e-4, max_rank=8), n_v=2,
        delta_max=0.0, max_iterations=3,
    ))


def _problem(pr: SlopePreset) -> Problem:
    lo, hi = pr.params.bounds
    w = 1.0 if pr.params.weight is None else pr.params.weight
    return Problem(
        name="slope",
        state_grid=Grid.of(Axis.uniform(lo, hi, pr.n, name="x")),
        action_grid=Grid.of(Axis.uniform(-1.0, 1.0, 5, name="u")),
        step=lambda s, a: (s + pr.params.dt * a).clamp(lo, hi),
        reward=lambda s, a: -w * s[:, 0] ** 2,
        gamma=pr.gamma,
        dt=pr.params.dt,
        params=pr.params,
    )


def _task(preset: SlopePreset) -> Task:
    return Task(
        name="slope_test",
        presets={"tiny": preset},
        default_preset="tiny",
        make_problem=_problem,
        initial_states=lambda pr, which, n, seed: uniform_starts(_problem(pr), n, seed or 0),
        success=lambda traj, params: traj[-1, :, 0].abs() <= 0.15,
        horizon=lambda pr: pr.horizon,
    )


TRAINED = SlopePreset()
# The same preset name, retuned in code after the run was trained: every part differs.
RETUNED = SlopePreset(params=SlopeParams(dt=0.2, bounds=(-2.0, 2.0), weight=3.0), n=31,
                      gamma=0.5, horizon=9.0,
                      solver=SolverConfig(value={"eps": 0.05}, max_iterations=7))


@pytest.fixture
def slope():
    register(_task(TRAINED))
    yield
    unregister("slope_test")


def _retune() -> None:
    register(_task(RETUNED), replace=True)


def _same_solution(a: Solution, b: Solution) -> None:
    assert a.iterations == b.iterations
    for x, y in zip(a.V.cores + a.A.cores, b.V.cores + b.A.cores, strict=True):
        assert torch.equal(x, y)
    assert torch.equal(a.rng_state, b.rng_state)


def test_every_shipped_preset_round_trips_through_json():
    for name in task_names():
        task = get_task(name)
        for key, pr in task.presets.items():
            back = from_json(type(pr), json.loads(json.dumps(to_json(pr))))
            assert back == pr, (name, key)
            assert task.make_problem(back).fingerprint == task.make_problem(pr).fingerprint


def test_a_run_reloads_its_own_configuration_after_the_code_preset_changed(slope, tmp_path):
    run = tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "2"]) == 0
    before = read_run(run)
    _retune()
    info = read_run(run)
    assert info.preset == before.preset == replace(
        TRAINED, solver=TRAINED.solver.replace(max_iterations=2))
    assert info.preset != get_task("slope_test").preset("tiny")
    d = json.loads((run / "run.json").read_text())
    assert d["problem"]["gamma"] == 0.9 and d["protocol"]["horizon"] == 3.0
    assert info.problem().fingerprint == d["fingerprint"]
    policy, _ = load_policy(run)  # the solution still matches its stored problem
    x = torch.tensor([[0.5]], dtype=torch.float64)
    assert policy(x).shape == (1, 1)


def test_resume_after_the_code_preset_changed_equals_uninterrupted(slope, tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(ref), "--quiet"]) == 0
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "1"]) == 0
    _retune()
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--resume",
                 "--iterations", "3"]) == 0
    _same_solution(Solution.load(run / "solution.pt"), Solution.load(ref / "solution.pt"))
    assert read_run(run).preset == TRAINED


def _as_version_1(d: dict) -> dict:
    """``run.json`` as the version-1 writer wrote it (preset name, solver, params, shapes)."""
    cfg = d["config"]
    return {"format": "ttdp.run", "version": 1, "ttdp_version": "0.1.0", "system": d["system"],
            "preset": d["preset"], "solver_overrides": d["solver_overrides"],
            "solver": cfg["solver"], "params": cfg["params"], "gamma": cfg["gamma"],
            "state_grid": [len(a["nodes"]) for a in d["problem"]["state_grid"]["axes"]],
            "action_grid": [len(a["nodes"]) for a in d["problem"]["action_grid"]["axes"]],
            "eval_every": d["protocol"]["eval_every"],
            "eval_episodes": d["protocol"]["eval_episodes"], "fingerprint": d["fingerprint"]}


def test_version_1_run_files_still_load(slope, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "2"]) == 0
    now = read_run(run)
    d = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(_as_version_1(d)))
    old = read_run(run)
    assert old.preset == now.preset and old.fingerprint == now.fingerprint
    load_policy(run)
    assert main(["evaluate", str(run), "--episodes", "5", "--json"]) == 0
    # resuming rewrites the file in the current version
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--resume",
                 "--iterations", "3"]) == 0
    assert json.loads((run / "run.json").read_text())["version"] == 2


def test_version_1_of_a_preset_gone_from_code_names_it(slope, tmp_path):
    run = tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "1"]) == 0
    d = _as_version_1(json.loads((run / "run.json").read_text()))
    (run / "run.json").write_text(json.dumps({**d, "preset": "gone"}))
    with pytest.raises(RunError, match="preset 'gone'"):
        read_run(run)


@pytest.mark.parametrize("change, match", [
    (lambda d: d["config"]["params"].update(dt="fast"), r"config\.params\.dt"),
    (lambda d: d["config"]["params"].update(mass=1.0), "unknown entries"),
    (lambda d: d["config"].update(n=2.5), r"config\.n.*integer"),
    (lambda d: d["config"]["params"].update(bounds=[1.0]), r"config\.params\.bounds"),
    (lambda d: d["config"]["solver"]["value"].update(eps=-1.0), "eps"),
    (lambda d: d.pop("config"), "config"),
    (lambda d: d.update(format="something.else"), "not a ttdp run file"),
    (lambda d: d.update(system="no_such_task"), "unknown system"),
])
def test_a_damaged_or_foreign_run_json_is_one_line_naming_the_file(slope, tmp_path, capsys,
                                                                     change, match):
    run = tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "1"]) == 0
    d = json.loads((run / "run.json").read_text())
    change(d)
    (run / "run.json").write_text(json.dumps(d))
    with pytest.raises(RunError, match=match) as e:
        read_run(run)
    assert str(run / "run.json") in str(e.value)
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("ttdp: error: corrupt run file") and err.count("\n") == 1
    assert str(run / "run.json") in err


def test_a_preset_that_cannot_be_stored_is_refused_before_training(tmp_path):
    @dataclass(frozen=True)
    class Opaque:
        params: SlopeParams = SlopeParams()
        gamma: float = 0.9
        horizon: float = 1.0
        solver: SolverConfig = field(default_factory=SolverConfig)
        hook: object = print

    with pytest.raises(ConfigJSONError, match=r"config\.hook"):
        to_json(Opaque())


# ---- the generated command line ---------------------------------------------------------------
def test_options_are_generated_for_every_field_of_the_task_config(slope, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["train", "slope_test", "--help"])
    out = capsys.readouterr().out
    for opt, default in (("--params.dt", "0.1"), ("--params.bounds", "-1.0,1.0"),
                         ("--params.weight", "none"), ("--n", "21"), ("--gamma", "0.9"),
                         ("--horizon", "3.0"), ("--solver.value.eps", "0.0001")):
        assert f"{opt} " in out and f"(default: {default})" in out, opt
    run = tmp_path / "run"
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--iterations", "1",
                 "--params.dt", "0.2", "--params.bounds=-2,2", "--params.weight", "2",
                 "--n", "11", "--gamma", "0.8"]) == 0
    pr = read_run(run).preset
    assert pr.params == SlopeParams(dt=0.2, bounds=(-2.0, 2.0), weight=2.0)
    assert (pr.n, pr.gamma) == (11, 0.8)
    nodes = json.loads((run / "run.json").read_text())["problem"]["state_grid"]["axes"][0]
    assert len(nodes["nodes"]) == 11 and nodes["nodes"][0] == -2.0
    # a changed task field cannot be resumed: it is another problem
    assert main(["train", "slope_test", "--out", str(run), "--quiet", "--resume",
                 "--gamma", "0.7"]) == 1
    assert "cannot resume" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["--n", "abc"], ["--params.bounds", "1"],
                                  ["--params.weight", "heavy"], ["--solver.ttgo.method", "x"]])
def test_unreadable_generated_option_values_exit_2_naming_the_option(slope, tmp_path, capsys,
                                                                     args):
    with pytest.raises(SystemExit) as e:
        main(["train", "slope_test", "--out", str(tmp_path / "r"), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ttdp: error: argument {args[0]}") and err.count("\n") == 1


def test_values_the_configuration_refuses_exit_2_naming_the_option(tmp_path, capsys):
    rc = main(["train", "pendulum", "--preset", "tiny", "--out", str(tmp_path / "r"),
               "--solver.alpha", "0"])
    assert rc == 2 and "--solver.alpha" in capsys.readouterr().err
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(tmp_path / "r"),
               "--params.mu_p", "-1"])
    err = capsys.readouterr().err
    assert rc == 2 and "--params.mu_p" in err and "mu_p" in err.split("--params.mu_p", 1)[1]


def test_pusher_params_options_reach_the_stored_config(capsys):
    with pytest.raises(SystemExit):
        main(["train", "pusher", "--preset", "tiny", "--help"])
    out = capsys.readouterr().out
    for opt in ("--params.mu_p", "--params.reward.mode", "--params.s_x_bounds", "--gamma",
                "--solver.ttgo.k", "--solver.warm.retry_factor"):
        assert f"{opt} " in out, opt
    assert "--grids" not in out  # a grid's axes are no scalar field
    from ttdp._cli_args import build_parser
    from ttdp._cli_config import config_from_options
    from ttdp.cli import _config_options

    argv = ["train", "pusher", "--preset", "tiny", "--out", "x", "--params.mu_p", "0.2",
            "--params.reward.mode", "authors", "--solver.value.max_rank", "9"]
    ns = build_parser(_config_options(argv)).parse_args(argv)
    pr, given = config_from_options(get_task("pusher").preset("tiny"), ns)
    assert pr.params.mu_p == 0.2 and pr.params.reward.mode == "authors"
    assert pr.solver.value.max_rank == 9 and len(given) == 3
    assert pr.grids == get_task("pusher").preset("tiny").grids


def test_a_version_1_pusher_run_file_loads_with_its_params(tmp_path):
    """The pusher's parameters were stored with their derived fields (``c``, ``rho``) and
    tuples as lists; the migration reads them back to the same preset."""
    run = tmp_path / "run"
    assert main(["train", "pusher", "--preset", "tiny", "--out", str(run), "--quiet",
                 "--iterations", "1", "--eval-every", "0"]) == 0
    now = read_run(run)
    d = json.loads((run / "run.json").read_text())
    v1 = _as_version_1(d)
    v1["params"] = now.preset.params.to_dict()  # what the version-1 writer stored
    assert "c" in v1["params"] and "rho" in v1["params"]
    (run / "run.json").write_text(json.dumps(v1))
    old = read_run(run)
    assert old.preset == now.preset and old.preset.grids == now.preset.grids
    load_policy(run)
