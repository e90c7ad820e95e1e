"""Train a pushing preset with MuJoCo itself as the forward model (``mujoco`` extra).

``python -m ttdp.mujoco_train RUN --preset quick_mujoco_f [--table FILE] [--workers 2]``
fills the memo of :class:`~ttdp.sim.mujoco_invariant.InvariantMujocoStep` for the preset's
grid (every canonical MuJoCo step the backups can ask for, through a process pool), then runs
the solver on the preset's problem with that step in place of the quasi-static model. The run
directory is an ordinary one (``run.json``, ``checkpoint.pt``, ``solution.pt``,
``history.json``) plus ``mujoco_forward.json`` (fill time, table size, queries, hit rate), so
``ttdp evaluate RUN [--sim mujoco]`` reads it as any other.

Only the backups use MuJoCo: the policy's run-time domain check (``Problem.admissible``, one
step ahead from the current, off-grid state) and the periodic evaluation during training use
the preset's quasi-static model, as ``ttdp evaluate`` does later.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["train_mujoco_forward", "main"]

FORWARD_FILE = "mujoco_forward.json"


def _executor(kind: str, workers: int):
    from .dp.executors import InProcessExecutor, PoolExecutor, RayExecutor

    if kind == "inprocess":
        return InProcessExecutor()
    if kind == "pool":
        return PoolExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers)
    raise ValueError(f"argument 'executor': expected 'inprocess', 'pool' or 'ray', got {kind!r}")


def train_mujoco_forward(
    path: str | os.PathLike, preset_name: str = "quick_mujoco_f", *,
    table_path: str | os.PathLike | None = None, executor: str = "pool", workers: int = 2,
    resume: bool = False, force: bool = False, max_iterations: int | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Fill the MuJoCo table of a pushing preset's grid and train the preset on it.

    Args:
        path: run directory.
        preset_name: a preset of the ``pusher`` task; its ``world`` (else ``params``) is the
            MuJoCo model.
        table_path: file of the canonical MuJoCo steps (loaded when present, saved while
            filling; default ``RUN/mujoco_table.pt``).
        executor: where the table fill runs: ``"inprocess"``, ``"pool"`` or ``"ray"``.
        workers: workers of the pool or Ray executor.
        resume: continue from ``RUN/checkpoint.pt``. force: overwrite a run in ``path``.
        max_iterations: override of the preset's solver setting (recorded in ``run.json``).
        log: progress lines (default: none).

    Returns:
        The report also written to ``RUN/mujoco_forward.json``.

    Raises:
        ttdp.runs.RunError: ``path`` already holds a run (without ``resume`` / ``force``), or
            there is no checkpoint to resume.
    """
    from ._io import atomic_write_text, remove_stale_temp_files
    from ._run_history import EvaluationRecord, HistoryFile
    from .dp import solve
    from .dp.checkpoint import check_compatible, load_checkpoint
    from .run_dir import (
        CHECKPOINT_FILE,
        HISTORY_FILE,
        RUN_FILE,
        SOLUTION_FILE,
        RunError,
        policy_from_solution,
        run_json,
    )
    from .sim.mujoco_invariant import (
        CanonicalTable,
        InvariantMujocoStep,
        grid_keys,
        table_fingerprint,
    )
    from .systems import get_task
    from .systems.rollout import evaluate_task

    say = log or (lambda _msg: None)
    task = get_task("pusher")
    preset = task.preset(preset_name)
    if max_iterations is not None:
        preset = preset.with_solver(max_iterations=max_iterations)
    world = preset.world or preset.params
    p = Path(path)
    ckpt = p / CHECKPOINT_FILE
    if resume and not ckpt.is_file():
        raise RunError(f"run '{p}' has no {CHECKPOINT_FILE} to resume from")
    if not resume and not force and ((p / RUN_FILE).exists() or ckpt.exists()):
        raise RunError(f"'{p}' already holds a run; use --resume, --force or another out")
    p.mkdir(parents=True, exist_ok=True)
    tpath = Path(table_path) if table_path is not None else p / "mujoco_table.pt"
    fp = table_fingerprint(world, _config())
    table = CanonicalTable.load(tpath, fp) if tpath.is_file() else None
    ex = _executor(executor, workers)
    try:
        step = InvariantMujocoStep(world, _config(), ex, chunk_size=1024, table=table)
        loaded = len(step.table)
        keys = grid_keys(preset.grids)
        t0 = time.perf_counter()
        ran = step.fill(keys, block=16384, path=tpath, progress=lambda d, n, s: say(
            f"table: {d}/{n} MuJoCo steps, {s:.0f} s"))
        fill_s = time.perf_counter() - t0
        say(f"table: {len(step.table)} canonical steps ({loaded} loaded, {ran} run in "
            f"{fill_s:.1f} s)")
        fill_stats = dict(step.stats.__dict__)
        step.stats = type(step.stats)()
        problem = replace(task.make_problem(preset), step=step)
        ck = None
        if resume:
            ck = load_checkpoint(ckpt)
            check_compatible(ck, problem, preset.solver)
        else:
            for name in (CHECKPOINT_FILE, SOLUTION_FILE, HISTORY_FILE, FORWARD_FILE):
                (p / name).unlink(missing_ok=True)
        remove_stale_temp_files(p)
        atomic_write_text(json.dumps(run_json(task, preset_name, preset), indent=1), p / RUN_FILE)
        history = HistoryFile()
        if ck is not None:
            history.iterations = [r.to_dict() for r in ck.history]
        every = preset.eval_every

        def callback(rec) -> bool:
            history.iterations = [r for r in history.iterations if r["iteration"] < rec.iteration]
            history.iterations.append(rec.to_dict())
            say(f"iteration {rec.iteration}: delta {rec.delta:.3g}, ranks V {max(rec.ranks_v)} "
                f"A {max(rec.ranks_a)}, {rec.total_seconds:.1f} s, hit rate "
                f"{step.stats.hit_rate:.6f}")
            if every > 0 and rec.iteration % every == 0:
                from .dp import Solution

                t1 = time.perf_counter()
                sol = Solution.load(ckpt)
                ev = evaluate_task(task, policy_from_solution(sol, task, preset), preset,
                                   episodes=preset.eval_episodes)
                history.evaluations.append(EvaluationRecord(
                    rec.iteration, ev.episodes, ev.success_rate, ev.strict_success_rate,
                    ev.left_domain_rate, time.perf_counter() - t1).__dict__)
                say(f"  model evaluation: {ev.success_rate:.1%} of {ev.episodes}")
            history.write(p / HISTORY_FILE)
            return False

        t0 = time.perf_counter()
        sol = solve(problem, preset.solver, callback=callback, resume=ck, checkpoint=ckpt)
        train_s = time.perf_counter() - t0
        sol.save(p / SOLUTION_FILE)
        history.write(p / HISTORY_FILE)
    finally:
        ex.close()
    last = sol.history[-1] if sol.history else None
    st = step.stats
    report = {
        "preset": preset_name,
        "table": {"file": os.fspath(tpath), "fingerprint": fp, "size": len(step.table),
                  "loaded": loaded, "run": ran, "grid_keys": int(keys.shape[0]),
                  "fill_seconds": fill_s, "executor": executor, "workers": workers,
                  "fill_stats": fill_stats},
        "training": {"seconds": train_s, "iterations": sol.iterations,
                     "stop_reason": str(getattr(sol.stop_reason, "value", sol.stop_reason)),
                     "ranks_v": list(last.ranks_v) if last else None,
                     "ranks_a": list(last.ranks_a) if last else None,
                     "delta": last.delta if last else None,
                     "queries": st.queries, "unique_per_call": st.unique, "hits": st.hits,
                     "misses": st.misses, "hit_rate": st.hit_rate,
                     "sim_seconds": st.sim_seconds, "calls": st.calls},
    }
    atomic_write_text(json.dumps(report, indent=1), p / FORWARD_FILE)
    return report


def _config():
    from .sim.mujoco_model import DEFAULT_CONFIG

    return DEFAULT_CONFIG


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring); returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m ttdp.mujoco_train",
                                 description="train a pushing preset with MuJoCo as f")
    ap.add_argument("run", help="run directory")
    ap.add_argument("--preset", default="quick_mujoco_f")
    ap.add_argument("--table", default=None, help="canonical MuJoCo steps file")
    ap.add_argument("--executor", default="pool", choices=("inprocess", "pool", "ray"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="torch threads of this process")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--max-iterations", type=int, default=None)
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(a.threads)
    report = train_mujoco_forward(a.run, a.preset, table_path=a.table, executor=a.executor,
                                  workers=a.workers, resume=a.resume, force=a.force,
                                  max_iterations=a.max_iterations,
                                  log=lambda m: print(m, flush=True))
    print(json.dumps(report["training"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
