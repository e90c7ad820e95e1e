"""Reading a run directory of any registered task: ``run.json``, solution, history, policy.

:func:`read_run` rebuilds the run's task and preset from ``run.json`` alone (format
``ttdp.run`` version 2: the whole preset as data, so a preset retuned in code later does not
change an old run; version-1 files, which named the preset and stored its solver and model
parameters, are migrated; another version is refused with a message naming it).
:func:`load_solution` and :func:`load_policy` give its solution and feedback law,
:func:`evaluate_run` evaluates a policy by the task's protocol. Writing (training, resuming)
is :mod:`ttdp.runs`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import torch

from . import __version__
from ._config_json import ConfigJSONError, from_json, to_json
from ._io import first_line
from ._run_history import parse_history
from .dp import Policy, Solution, SolverConfig
from .dp.checkpoint import CheckpointError
from .systems import Evaluation, Task, get_task
from .systems.rollout import evaluate_task
from .systems.task import preset_field

__all__ = [
    "RunError",
    "RunWarning",
    "RunInfo",
    "read_run",
    "run_json",
    "check_solution",
    "load_solution",
    "load_policy",
    "policy_from_solution",
    "read_history",
    "evaluate_run",
    "RUN_FILE",
    "CHECKPOINT_FILE",
    "SOLUTION_FILE",
    "HISTORY_FILE",
    "EVAL_EPISODES",
]

RUN_FILE = "run.json"
CHECKPOINT_FILE = "checkpoint.pt"
SOLUTION_FILE = "solution.pt"
HISTORY_FILE = "history.json"
SIMULATORS = ("model", "mujoco")
"""Simulators of :func:`evaluate_run`: the task's own model, or MuJoCo (``mujoco`` extra; the
tasks whose protocol takes a ``simulator``)."""
RUN_FORMAT, RUN_VERSION = "ttdp.run", 2
EVAL_EPISODES = 100
"""Episodes of the periodic evaluation of a task whose preset does not set ``eval_episodes``."""


class RunError(ValueError):
    """A run directory is missing, incomplete, corrupt, or belongs to another preset."""


class RunWarning(UserWarning):
    """A run file was damaged and set aside; training went on from what could be recovered."""


@dataclass(frozen=True)
class RunInfo:
    """What ``run.json`` records.

    Attributes:
        path: the run directory.
        system: the task's registered name, e.g. ``"pusher"``.
        preset: the run's preset as ``run.json`` stores it (solver overrides included), not
            the preset of that name in code.
        fingerprint: the problem fingerprint recorded at training time (``None`` in run files
            written before it was recorded).
        preset_name: the preset's name in the task's registry.
    """

    path: Path
    system: str
    preset: Any
    fingerprint: str | None = None
    preset_name: str = ""

    @property
    def task(self) -> Task:
        """The registered task of the run."""
        return get_task(self.system)

    def problem(self):
        """The run's :class:`~ttdp.dp.Problem` (built by the task from the preset)."""
        return self.task.make_problem(self.preset)


def _overrides_dict(preset: Any, base: Any) -> dict[str, Any]:
    mine, ref = preset.solver.to_dict(), base.solver.to_dict()
    return {k: v for k, v in mine.items() if ref.get(k) != v}


def run_json(task: Task, name: str, preset: Any) -> dict[str, Any]:
    """The content of ``run.json`` for preset ``name`` of ``task`` (format version 2).

    ``"config"`` is the whole preset as data (:func:`ttdp._config_json.to_json`), from which
    :func:`read_run` rebuilds it; ``"problem"`` (the grids with their nodes, discount, step,
    fingerprint) and ``"protocol"`` (the evaluation settings) describe what was trained, for
    readers and for the checks on reload; ``"solver_overrides"`` lists the solver fields that
    differ from the preset of that name in code when the run started.

    Raises:
        ConfigJSONError: the preset holds a value that does not survive the trip through JSON
            (the message names the entry).
    """
    problem = task.make_problem(preset)
    config = to_json(preset)
    if from_json(type(preset), json.loads(json.dumps(config))) != preset:
        raise ConfigJSONError(f"preset {name!r} of task {task.name!r} does not read back equal "
                              f"from its JSON form; its fields need type annotations that "
                              f"rebuild them")
    base = task.presets.get(name)
    return {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "ttdp_version": __version__,
        "system": task.name,
        "preset": name,
        "config": config,
        "problem": {
            "name": problem.name,
            "state_grid": problem.state_grid.to_dict(),
            "action_grid": problem.action_grid.to_dict(),
            "state_order": list(problem.state_order),
            "gamma": problem.gamma,
            "dt": problem.dt,
        },
        "protocol": {
            "initial_sets": list(task.initial_sets),
            "horizon": task.horizon(preset),
            "eval_every": preset_field(preset, "eval_every", 0),
            "eval_episodes": preset_field(preset, "eval_episodes", EVAL_EPISODES),
        },
        "solver_overrides": {} if base is None else _overrides_dict(preset, base),
        "fingerprint": problem.fingerprint,
    }


def _preset_class(task: Task, name: str) -> type:
    # the class of the preset of that name, or of the task's default one if the name has gone
    return type(task.presets[name] if name in task.presets else task.preset())


def _preset_v1(task: Task, name: str, d: dict[str, Any]) -> Any:
    """Migration of a version-1 file (preset name, solver, params, gamma; grids by preset name
    from code): the preset in code with the stored values put back. Its grid sizes were only
    recorded as shapes; the recorded fingerprint catches a grid changed in code since."""
    if name not in task.presets:
        raise ValueError(f"version-1 run file of preset {name!r}, which task {task.name!r} no "
                         f"longer has (presets {sorted(task.presets)})")
    preset = task.preset(name)
    over = d.get("solver_overrides", {})
    if not isinstance(over, dict):
        raise ValueError(f"'solver_overrides' must be an object, got {type(over).__name__}")
    stored = d.get("solver")
    base = SolverConfig.from_dict(stored).to_dict() if isinstance(stored, dict) else (
        preset.solver.to_dict())
    if over or isinstance(stored, dict):
        preset = replace(preset, solver=SolverConfig.from_dict({**base, **over}))
    changes: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(preset)}
    if isinstance(d.get("params"), dict) and "params" in names:
        changes["params"] = from_json(type(preset.params), d["params"], "params")
    if "gamma" in d and "gamma" in names:
        changes["gamma"] = from_json(float, d["gamma"], "gamma")
    for key in ("eval_every", "eval_episodes"):
        if key in names and isinstance(d.get(key), int):
            changes[key] = d[key]
    return replace(preset, **changes) if changes else preset


def read_run(path: str | os.PathLike) -> RunInfo:
    """Read ``run.json`` of a run directory: the task by name, the preset rebuilt from the file
    alone (version 2; version 1 files are migrated, see :func:`_preset_v1`).

    Raises:
        RunError: missing directory or file, unreadable JSON, unknown system, a version this
            ttdp does not read, or a configuration that does not rebuild (one line, naming the
            file).
    """
    p = Path(path)
    if not p.is_dir():
        raise RunError(f"run directory '{p}' does not exist")
    f = p / RUN_FILE
    if not f.is_file():
        raise RunError(f"'{p}' is not a ttdp run directory (no {RUN_FILE})")
    try:
        d = json.loads(f.read_text())
        if not isinstance(d, dict):
            raise ValueError(f"expected a JSON object, got {type(d).__name__}")
        if d.get("format") != RUN_FORMAT:
            raise ValueError("not a ttdp run file")
        version = d.get("version", 1)
        if version not in (1, RUN_VERSION):
            raise ValueError(f"run file format version {version!r}; this ttdp reads "
                             f"versions 1 and {RUN_VERSION}")
        system, name = d["system"], d["preset"]
        if not isinstance(name, str):
            raise ValueError(f"'preset' must be a name, got {name!r}")
        try:
            task = get_task(system)
        except ValueError:
            raise ValueError(f"unknown system {system!r}") from None
        if version == 1:
            preset = _preset_v1(task, name, d)
        else:
            preset = from_json(_preset_class(task, name), d["config"])
        fp = d.get("fingerprint")
        if fp is not None and not isinstance(fp, str):
            raise ValueError(f"'fingerprint' must be a string, got {fp!r}")
    except (ValueError, KeyError, TypeError, AttributeError, OSError) as e:
        raise RunError(f"corrupt run file '{f}': {first_line(e) or type(e).__name__}") from None
    return RunInfo(p, system, preset, fp, name)


def policy_from_solution(solution: Solution, task: Task, preset: Any) -> Policy:
    """The feedback law of ``solution`` with the task's projection and domain constraint."""
    # the problem's projection (onto the grid's extent) and its domain constraint: the policy
    # never leaves the domain. Policy.act itself checks shape, finiteness and discrete choices.
    problem = task.make_problem(preset)
    return Policy(solution, project=problem.project, admissible=problem.admissible)


def evaluate_run(
    policy: Callable[[torch.Tensor], torch.Tensor],
    run: RunInfo,
    *,
    episodes: int,
    which: str | None = None,
    seed: int | None = None,
    sim: str = "model",
    **options: Any,
) -> Evaluation:
    """Closed-loop evaluation of ``policy`` by the run's task protocol.

    Args:
        policy: ``(N, d_s) -> (N, d_a)``.
        run: the run (task and preset).
        episodes: number of seeded starts.
        which: initial-state set (default: the task's first, e.g. ``"full"``).
        seed: generator seed (``None``: the set's fixed seed).
        sim: ``"model"`` (the task's own dynamics) or ``"mujoco"`` (the ``mujoco`` extra; tasks
            whose protocol takes a ``simulator``).
        **options: task-specific options (the pusher: ``params``, ``disturbance``).

    Returns:
        :class:`~ttdp.systems.Evaluation`.
    """
    if sim not in SIMULATORS:
        raise ValueError(f"argument 'sim': expected one of {SIMULATORS}, got {sim!r}")
    if sim == "mujoco":
        from .sim.mujoco import MujocoSimulator

        # The simulated world is the physical system, not the model the policy was trained
        # on (a preset trained on fitted parameters names its world).
        world = preset_field(run.preset, "world", None) or run.preset.params
        options["simulator"] = MujocoSimulator(options.get("params", world))
    return evaluate_task(run.task, policy, run.preset, episodes=episodes, which=which,
                         seed=seed, **options)


def check_solution(solution: Solution, run: RunInfo, where: str | os.PathLike) -> None:
    """Raise :class:`RunError` unless ``solution`` belongs to ``run``: the problem fingerprint
    recorded in ``run.json`` and that of its preset, and the preset's solver configuration
    (up to the fields a resume may change), must match the solution's."""
    expected = run.problem().fingerprint
    if run.fingerprint is not None and run.fingerprint != expected:
        raise RunError(
            f"run '{run.path}': preset {run.preset_name!r} no longer describes the problem this "
            f"run was trained on (fingerprint {run.fingerprint} in {RUN_FILE}, {expected} now)"
        )
    if solution.fingerprint != expected:
        raise RunError(
            f"'{where}' does not belong to run '{run.path}': it solves problem "
            f"'{solution.problem.get('name')}' (fingerprint {solution.fingerprint}), the run's "
            f"preset {run.preset_name!r} has fingerprint {expected}"
        )
    try:
        run.preset.solver.check_resumable(solution.config.to_dict(), "solution")
    except ValueError as e:
        raise RunError(f"'{where}' does not belong to run '{run.path}': {first_line(e)}") from None


def load_solution(run: RunInfo) -> Solution:
    """The run's final solution, or its latest checkpoint if training has not finished.

    Raises:
        RunError: neither file exists, the file is corrupt, or it belongs to another run
            (problem fingerprint or solver configuration differ from ``run.json``'s).
    """
    for name in (SOLUTION_FILE, CHECKPOINT_FILE):
        f = run.path / name
        if f.is_file():
            try:
                sol = Solution.load(f)
            except (CheckpointError, ValueError) as e:
                raise RunError(f"corrupt file '{f}': {first_line(e)}") from None
            check_solution(sol, run, f)
            return sol
    raise RunError(f"run '{run.path}' has no {SOLUTION_FILE} or {CHECKPOINT_FILE}; train it first")


def load_policy(path: str | os.PathLike) -> tuple[Policy, RunInfo]:
    """The feedback law of a run directory and the run's info."""
    run = read_run(path)
    return policy_from_solution(load_solution(run), run.task, run.preset), run


def read_history(run: RunInfo) -> dict[str, list[dict]]:
    """``history.json`` as ``{"iterations": [...], "evaluations": [...]}`` (empty if absent).

    Every iteration record parses as an :class:`~ttdp.dp.IterationRecord` and every evaluation
    record holds the numeric fields of :class:`EvaluationRecord`.

    Raises:
        RunError: unreadable JSON, missing lists, or a record with missing or non-numeric
            entries.
    """
    f = run.path / HISTORY_FILE
    if not f.is_file():
        return {"iterations": [], "evaluations": []}
    try:
        return parse_history(f.read_text())
    except (ValueError, KeyError, TypeError, AttributeError, OSError) as e:
        raise RunError(f"corrupt history '{f}': {first_line(e) or type(e).__name__}") from None
