"""Training runs on disk, for any registered task: a run directory holds the task and preset,
checkpoints, solution and history.

Layout of ``RUN_DIR``:

- ``run.json``: task (``system``), preset name and the whole resolved preset (grids, model
  parameters, discount, solver configuration, evaluation settings), from which the run
  reloads and resumes whatever the presets in code say later (format ``ttdp.run`` version 2);
- ``checkpoint.pt``: the solver state after the last finished iteration (atomic writes);
- ``solution.pt``: the final solution (written when training ends);
- ``history.json``: per-iteration records and the periodic closed-loop evaluations.

:func:`train` runs (or resumes) a run; reading a run directory (:func:`read_run`,
:func:`load_policy`, :func:`evaluate_run`) is :mod:`ttdp.run_dir`, re-exported here.
"""
from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ._io import atomic_write_text, first_line, remove_stale_temp_files
from ._run_history import EvaluationRecord
from ._run_history import HistoryFile as _History
from .dp import IterationRecord, Solution, solve
from .dp.checkpoint import Checkpoint, CheckpointError, check_compatible, load_checkpoint
from .run_dir import (
    CHECKPOINT_FILE,
    EVAL_EPISODES,
    HISTORY_FILE,
    RUN_FILE,
    SOLUTION_FILE,
    RunError,
    RunInfo,
    RunWarning,
    check_solution,
    evaluate_run,
    load_policy,
    load_solution,
    policy_from_solution,
    read_history,
    read_run,
    run_json,
)
from .systems import Task, get_task
from .systems.rollout import evaluate_task
from .systems.task import preset_field

__all__ = [
    "RunError",
    "RunWarning",
    "RunInfo",
    "EvaluationRecord",
    "train",
    "read_run",
    "check_solution",
    "load_solution",
    "load_policy",
    "evaluate_run",
    "read_history",
    "format_eta",
    "RUN_FILE",
    "CHECKPOINT_FILE",
    "SOLUTION_FILE",
    "HISTORY_FILE",
]


def _evaluate(sol: Solution, iteration: int, task: Task, preset: Any) -> EvaluationRecord:
    t0 = time.perf_counter()
    ev = evaluate_task(task, policy_from_solution(sol, task, preset), preset,
                       episodes=preset_field(preset, "eval_episodes", EVAL_EPISODES))
    return EvaluationRecord(iteration, ev.episodes, ev.success_rate, ev.strict_success_rate,
                            ev.left_domain_rate, time.perf_counter() - t0)


def _resume_state(p: Path, task: Task, name: str, preset: Any,
                  problem) -> tuple[Checkpoint, _History]:
    """Checks a run can be resumed (nothing is written) and recovers its history."""
    old = read_run(p)
    if old.system != task.name:
        raise RunError(f"run '{p}' was trained on task {old.system!r}, not {task.name!r}")
    if old.preset_name != name:
        raise RunError(f"run '{p}' was trained with preset {old.preset_name!r}, not {name!r}")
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
    preset: Any,
    *,
    system: str = "pusher",
    preset_name: str | None = None,
    resume: bool = False,
    force: bool = False,
    on_iteration: Callable[[IterationRecord, int], None] | None = None,
    on_evaluation: Callable[[EvaluationRecord], None] | None = None,
) -> Solution:
    """Train (or resume) a run in ``path``.

    Args:
        path: run directory (created if needed).
        preset: the task's preset (with any solver overrides).
        system: the registered task, e.g. ``"pusher"`` or ``"pendulum"``.
        preset_name: the preset's name in the task's registry (default: ``preset.name``).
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
            checkpoint, a corrupt one, or one of another preset or configuration; or the
            preset's ``forward`` is not the task's model (such presets have their own driver).
        ValueError: ``path`` is empty.
    """
    try:
        task = get_task(system)
    except ValueError as e:
        raise RunError(first_line(e)) from None
    key = preset_name if preset_name is not None else getattr(preset, "name", None)
    if key not in task.presets:
        raise RunError(f"argument 'preset_name': task {task.name!r} has presets "
                       f"{sorted(task.presets)}, got {key!r}")
    if not os.fspath(path).strip():
        raise ValueError("argument 'path': expected a run directory, got an empty path")
    if getattr(preset, "forward", "model") != "model":
        raise RunError(f"preset {key!r} trains with {preset.forward!r} as the transition "
                       f"function, which this command does not run: use `python -m "
                       f"ttdp.{preset.forward}_train RUN --preset {key}`")
    p = Path(path)
    ckpt = p / CHECKPOINT_FILE
    problem = task.make_problem(preset)
    content = json.dumps(run_json(task, key, preset), indent=1)  # refuses an unstorable preset
    ck = None
    if resume:
        ck, history = _resume_state(p, task, key, preset, problem)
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
    atomic_write_text(content, p / RUN_FILE)
    every = preset_field(preset, "eval_every", 0)

    def evaluation_due(k: int) -> bool:
        return every > 0 and k > 0 and k % every == 0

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
        record(_evaluate(Solution.from_checkpoint(ck, preset.solver), ck.iteration, task, preset))
        history.write(p / HISTORY_FILE)

    def callback(rec: IterationRecord) -> bool:
        history.iterations = [r for r in history.iterations if r["iteration"] < rec.iteration]
        history.iterations.append(rec.to_dict())
        if on_iteration is not None:
            on_iteration(rec, preset.solver.max_iterations)
        if evaluation_due(rec.iteration):
            record(_evaluate(Solution.load(ckpt), rec.iteration, task, preset))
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
