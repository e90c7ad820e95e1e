"""Training runs on disk: a run directory holds the preset, checkpoints, solution and history.

Layout of ``RUN_DIR``:

- ``run.json``: system, preset name, solver configuration, model parameters, grid sizes;
- ``checkpoint.pt``: the solver state after the last finished iteration (atomic writes);
- ``solution.pt``: the final solution (written when training ends);
- ``history.json``: per-iteration records and the periodic closed-loop evaluations.

:func:`train` runs (or resumes) a run, :func:`load_policy` gives its feedback law.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import torch

from . import __version__
from ._io import atomic_write_text, first_line, remove_stale_temp_files
from ._run_history import EvaluationRecord, parse_history
from ._run_history import HistoryFile as _History
from .dp import IterationRecord, Policy, Solution, SolverConfig, solve
from .dp.checkpoint import Checkpoint, CheckpointError, check_compatible, load_checkpoint
from .presets import PusherTrainPreset, get_train_preset
from .sim import initial_states, rollout

__all__ = [
    "RunError",
    "RunWarning",
    "RunInfo",
    "EvaluationRecord",
    "train",
    "read_run",
    "load_solution",
    "load_policy",
    "evaluate_policy",
    "read_history",
]

RUN_FILE = "run.json"
CHECKPOINT_FILE = "checkpoint.pt"
SOLUTION_FILE = "solution.pt"
HISTORY_FILE = "history.json"
SIMULATORS = ("model", "mujoco")
"""Simulators of :func:`evaluate_policy`: the quasi-static model, or MuJoCo (``mujoco`` extra)."""
SYSTEMS = ("pusher",)


class RunError(ValueError):
    """A run directory is missing, incomplete, corrupt, or belongs to another preset."""


class RunWarning(UserWarning):
    """A run file was damaged and set aside; training went on from what could be recovered."""


@dataclass(frozen=True)
class RunInfo:
    """What ``run.json`` records.

    Attributes:
        path: the run directory.
        system: ``"pusher"``.
        preset: the preset, with the run's solver overrides (device, dtype, iterations) applied.
        fingerprint: the problem fingerprint recorded at training time (``None`` in run files
            written before it was recorded).
    """

    path: Path
    system: str
    preset: PusherTrainPreset
    fingerprint: str | None = None


def _overrides_dict(preset: PusherTrainPreset, base: PusherTrainPreset) -> dict[str, Any]:
    mine, ref = preset.solver.to_dict(), base.solver.to_dict()
    return {k: v for k, v in mine.items() if ref.get(k) != v}


def _run_json(system: str, preset: PusherTrainPreset) -> dict[str, Any]:
    base = get_train_preset(preset.name)
    return {
        "format": "ttdp.run",
        "version": 1,
        "ttdp_version": __version__,
        "system": system,
        "preset": preset.name,
        "solver_overrides": _overrides_dict(preset, base),
        "solver": preset.solver.to_dict(),
        "params": preset.params.to_dict(),
        "gamma": preset.gamma,
        "state_grid": list(preset.grids.state.shape),
        "action_grid": list(preset.grids.action.shape),
        "eval_every": preset.eval_every,
        "eval_episodes": preset.eval_episodes,
        "fingerprint": preset.problem().fingerprint,
    }


def read_run(path: str | os.PathLike) -> RunInfo:
    """Read ``run.json`` of a run directory.

    Raises:
        RunError: missing directory or file, unreadable JSON, unknown system or preset.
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
        if d.get("format") != "ttdp.run":
            raise ValueError("not a ttdp run file")
        system, name = d["system"], d["preset"]
        if system not in SYSTEMS:
            raise ValueError(f"unknown system {system!r}")
        preset = get_train_preset(name)
        over = d.get("solver_overrides", {})
        if not isinstance(over, dict):
            raise ValueError(f"'solver_overrides' must be an object, got {type(over).__name__}")
        if over:
            merged = {**preset.solver.to_dict(), **over}
            preset = replace(preset, solver=SolverConfig.from_dict(merged))
        fp = d.get("fingerprint")
        if fp is not None and not isinstance(fp, str):
            raise ValueError(f"'fingerprint' must be a string, got {fp!r}")
    except (ValueError, KeyError, TypeError, AttributeError, OSError) as e:
        raise RunError(f"corrupt run file '{f}': {first_line(e) or type(e).__name__}") from None
    return RunInfo(p, system, preset, fp)


def _policy_from_solution(solution: Solution, preset: PusherTrainPreset) -> Policy:
    # the problem's projection (onto the grid's extent) and its domain constraint: the policy
    # never pushes the block out of the domain. Policy.act itself checks shape, finiteness and
    # that the face is one of the grid's faces.
    problem = preset.problem()
    return Policy(solution, project=problem.project, admissible=problem.admissible)


def evaluate_policy(
    policy: Callable[[torch.Tensor], torch.Tensor],
    preset: PusherTrainPreset,
    *,
    episodes: int,
    which: str = "full",
    seed: int | None = None,
    params=None,
    disturbance=None,
    sim: str = "model",
):
    """Closed-loop rollouts from a seeded initial-state set (spec section 8).

    Args:
        policy: ``(N, 6) -> (N, 3)``.
        preset: the training preset (model parameters and dt).
        episodes: number of initial states (a prefix of the set of 1,000 when ``seed`` is None).
        which: ``"central"`` or ``"full"``.
        seed: generator seed; ``None`` uses the set's fixed seed.
        params: model to evaluate on (default: the training model).
        disturbance: optional :class:`~ttdp.sim.DisturbanceScenario`.
        sim: ``"model"`` (the quasi-static model) or ``"mujoco"`` (:mod:`ttdp.sim.mujoco`, the
            ``mujoco`` extra), the simulator of the episodes.

    Returns:
        :class:`~ttdp.sim.RolloutResult` (trajectories not recorded).
    """
    params = preset.params if params is None else params
    x0 = initial_states(which, n=episodes, seed=seed, params=params)
    if sim not in SIMULATORS:
        raise ValueError(f"argument 'sim': expected one of {SIMULATORS}, got {sim!r}")
    simulator = None
    if sim == "mujoco":
        from .sim.mujoco import MujocoSimulator

        simulator = MujocoSimulator(params)
    return rollout(policy, x0, params, record=False, disturbance=disturbance,
                   discount=preset.gamma, simulator=simulator)


def check_solution(solution: Solution, run: RunInfo, where: str | os.PathLike) -> None:
    """Raise :class:`RunError` unless ``solution`` belongs to ``run``: the problem fingerprint
    recorded in ``run.json`` and that of its preset, and the preset's solver configuration
    (up to the fields a resume may change), must match the solution's."""
    expected = run.preset.problem().fingerprint
    if run.fingerprint is not None and run.fingerprint != expected:
        raise RunError(
            f"run '{run.path}': preset {run.preset.name!r} no longer describes the problem this "
            f"run was trained on (fingerprint {run.fingerprint} in {RUN_FILE}, {expected} now)"
        )
    if solution.fingerprint != expected:
        raise RunError(
            f"'{where}' does not belong to run '{run.path}': it solves problem "
            f"'{solution.problem.get('name')}' (fingerprint {solution.fingerprint}), the run's "
            f"preset {run.preset.name!r} has fingerprint {expected}"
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
    return _policy_from_solution(load_solution(run), run.preset), run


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


def _evaluate(sol: Solution, iteration: int, preset: PusherTrainPreset) -> EvaluationRecord:
    t0 = time.perf_counter()
    res = evaluate_policy(_policy_from_solution(sol, preset), preset,
                          episodes=preset.eval_episodes)
    m = res.metrics
    return EvaluationRecord(iteration, m.n, m.success_rate, m.strict_success_rate,
                            m.left_domain_rate, time.perf_counter() - t0)


def _resume_state(p: Path, preset: PusherTrainPreset, problem) -> tuple[Checkpoint, _History]:
    """Checks a run can be resumed (nothing is written) and recovers its history."""
    old = read_run(p)
    if old.preset.name != preset.name:
        raise RunError(
            f"run '{p}' was trained with preset {old.preset.name!r}, not {preset.name!r}"
        )
    ckpt = p / CHECKPOINT_FILE
    if not ckpt.is_file():
        raise RunError(f"run '{p}' has no {CHECKPOINT_FILE} to resume from")
    try:
        ck = load_checkpoint(ckpt)
    except CheckpointError as e:
        raise RunError(f"corrupt checkpoint '{ckpt}': {first_line(e)}") from None
    try:
        check_compatible(ck, problem, preset.solver)
    except ValueError as e:
        raise RunError(f"cannot resume '{p}': {first_line(e)}") from None
    history = _History()
    # The checkpoint's own history is authoritative: history.json may lag it by one
    # iteration if the run was killed between the two writes.
    history.iterations = [r.to_dict() for r in ck.history]
    try:
        evs = read_history(old)["evaluations"]
    except RunError as e:
        # The evaluations are a by-product of the checkpointed iterates: a damaged history must
        # not block the run. Keep the damaged file for inspection.
        bad = p / (HISTORY_FILE + ".corrupt")
        os.replace(p / HISTORY_FILE, bad)
        warnings.warn(f"{e}; moved it to '{bad}', continuing from the checkpoint (earlier "
                      f"periodic evaluations are lost)", RunWarning, stacklevel=3)
        evs = []
    seen: set[int] = set()
    for e in evs:
        if e["iteration"] <= ck.iteration and e["iteration"] not in seen:
            seen.add(e["iteration"])
            history.evaluations.append(e)
    return ck, history


def train(
    path: str | os.PathLike,
    preset: PusherTrainPreset,
    *,
    system: str = "pusher",
    resume: bool = False,
    force: bool = False,
    on_iteration: Callable[[IterationRecord, int], None] | None = None,
    on_evaluation: Callable[[EvaluationRecord], None] | None = None,
) -> Solution:
    """Train (or resume) a run in ``path``.

    Args:
        path: run directory (created if needed).
        preset: training preset (with any solver overrides).
        system: ``"pusher"``.
        resume: continue from ``checkpoint.pt``; the directory must hold a run of the same preset.
        force: start afresh even if the directory holds a run (its files are replaced).
        on_iteration: called with each :class:`~ttdp.dp.IterationRecord` and the iteration cap.
        on_evaluation: called with each periodic :class:`EvaluationRecord`.

    Returns:
        The final :class:`~ttdp.dp.Solution` (also written to ``solution.pt``).

    On resume, nothing in the directory changes until the checkpoint has been read and checked
    against ``preset``; a damaged ``history.json`` is moved aside (``history.json.corrupt``,
    with a :class:`RunWarning`) and rebuilt from the checkpoint; a periodic evaluation that a
    kill lost is redone from the checkpoint; temp files of interrupted writes are removed.

    Raises:
        RunError: the directory holds another run (without ``resume``), or resume finds no
            checkpoint, a corrupt one, or one of another preset or configuration.
        ValueError: ``path`` is empty.
    """
    if system not in SYSTEMS:
        raise RunError(f"argument 'system': expected one of {SYSTEMS}, got {system!r}")
    if not os.fspath(path).strip():
        raise ValueError("argument 'path': expected a run directory, got an empty path")
    p = Path(path)
    ckpt = p / CHECKPOINT_FILE
    problem = preset.problem()
    ck = None
    if resume:
        ck, history = _resume_state(p, preset, problem)
    else:
        if not force and ((p / RUN_FILE).exists() or ckpt.exists()):
            raise RunError(f"'{p}' already holds a run; use --resume, --force or another --out")
        p.mkdir(parents=True, exist_ok=True)
        for name in (CHECKPOINT_FILE, SOLUTION_FILE, HISTORY_FILE):
            (p / name).unlink(missing_ok=True)
        history = _History()
    # Temp files of writes that a kill interrupted (the targets themselves are intact).
    remove_stale_temp_files(p)
    # Written only once the run is known to be startable or resumable.
    atomic_write_text(json.dumps(_run_json(system, preset), indent=1), p / RUN_FILE)

    def evaluation_due(k: int) -> bool:
        return preset.eval_every > 0 and k > 0 and k % preset.eval_every == 0

    def record(ev: EvaluationRecord) -> None:
        history.evaluations = [e for e in history.evaluations if e["iteration"] != ev.iteration]
        history.evaluations.append(ev.__dict__)
        history.evaluations.sort(key=lambda e: e["iteration"])
        if on_evaluation is not None:
            on_evaluation(ev)

    if ck is not None and evaluation_due(ck.iteration) and not any(
        e["iteration"] == ck.iteration for e in history.evaluations
    ):
        # A kill during (or right after) the evaluation of the checkpointed iterate lost its
        # record: the solver writes the checkpoint before calling back. Redo it from the same
        # iterate (the evaluation is deterministic) before going on.
        record(_evaluate(Solution.from_checkpoint(ck, preset.solver), ck.iteration, preset))
        history.write(p / HISTORY_FILE)

    def callback(rec: IterationRecord) -> bool:
        history.iterations = [r for r in history.iterations if r["iteration"] < rec.iteration]
        history.iterations.append(rec.to_dict())
        if on_iteration is not None:
            on_iteration(rec, preset.solver.max_iterations)
        if evaluation_due(rec.iteration):
            record(_evaluate(Solution.load(ckpt), rec.iteration, preset))
        history.write(p / HISTORY_FILE)
        return False

    sol = solve(problem, preset.solver, callback=callback, resume=ck, checkpoint=ckpt)
    sol.save(p / SOLUTION_FILE)
    history.write(p / HISTORY_FILE)
    return sol


def format_eta(seconds: float) -> str:
    """``'1h02m'``, ``'4m05s'`` or ``'12s'``."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    if s >= 3600:
        return f"{s // 3600}h{(s % 3600) // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"
