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
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import torch

from . import __version__
from ._io import atomic_write_text
from .dp import IterationRecord, Policy, Solution, SolverConfig, solve
from .dp.checkpoint import CheckpointError
from .presets import PusherTrainPreset, get_train_preset
from .sim import initial_states, rollout
from .systems.pusher_slider import project

__all__ = [
    "RunError",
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


@dataclass(frozen=True)
class RunInfo:
    """What ``run.json`` records.

    Attributes:
        path: the run directory.
        system: ``"pusher"``.
        preset: the preset, with the run's solver overrides (device, dtype, iterations) applied.
    """

    path: Path
    system: str
    preset: PusherTrainPreset


@dataclass(frozen=True)
class EvaluationRecord:
    """A periodic closed-loop evaluation during training.

    Attributes:
        iteration: solver iteration after which the policy was evaluated.
        episodes: number of seeded starts (full domain).
        success_rate: primary success rate in [0, 1].
        strict_success_rate: strict success rate in [0, 1].
        left_domain_rate: fraction of episodes that left the domain.
        seconds: wall time of the evaluation.
    """

    iteration: int
    episodes: int
    success_rate: float
    strict_success_rate: float
    left_domain_rate: float
    seconds: float


@dataclass
class _History:
    iterations: list[dict] = field(default_factory=list)
    evaluations: list[dict] = field(default_factory=list)

    def write(self, path: Path) -> None:
        text = json.dumps({"iterations": self.iterations, "evaluations": self.evaluations},
                          indent=1)
        atomic_write_text(text, path)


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
        if d.get("format") != "ttdp.run":
            raise ValueError("not a ttdp run file")
        system, name = d["system"], d["preset"]
        if system not in SYSTEMS:
            raise ValueError(f"unknown system {system!r}")
        preset = get_train_preset(name)
        over = dict(d.get("solver_overrides", {}))
        if over:
            merged = {**preset.solver.to_dict(), **over}
            preset = replace(preset, solver=SolverConfig.from_dict(merged))
    except (ValueError, KeyError, TypeError) as e:
        raise RunError(f"corrupt run file '{f}': {e}") from None
    return RunInfo(p, system, preset)


def _policy_from_solution(solution: Solution, preset: PusherTrainPreset) -> Policy:
    return Policy(solution, project=partial(project, params=preset.params, validate=False))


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
    return rollout(
        policy, x0, params, record=False, disturbance=disturbance, simulator=simulator
    )


def load_solution(run: RunInfo) -> Solution:
    """The run's final solution, or its latest checkpoint if training has not finished.

    Raises:
        RunError: neither file exists, or the file is corrupt.
    """
    for name in (SOLUTION_FILE, CHECKPOINT_FILE):
        f = run.path / name
        if f.is_file():
            try:
                return Solution.load(f)
            except (CheckpointError, ValueError) as e:
                raise RunError(f"corrupt file '{f}': {e}") from None
    raise RunError(f"run '{run.path}' has no {SOLUTION_FILE} or {CHECKPOINT_FILE}; train it first")


def load_policy(path: str | os.PathLike) -> tuple[Policy, RunInfo]:
    """The feedback law of a run directory and the run's info."""
    run = read_run(path)
    return _policy_from_solution(load_solution(run), run.preset), run


def read_history(run: RunInfo) -> dict[str, list[dict]]:
    """``history.json`` as ``{"iterations": [...], "evaluations": [...]}`` (empty if absent)."""
    f = run.path / HISTORY_FILE
    if not f.is_file():
        return {"iterations": [], "evaluations": []}
    try:
        d = json.loads(f.read_text())
        return {"iterations": list(d["iterations"]), "evaluations": list(d["evaluations"])}
    except (ValueError, KeyError, TypeError) as e:
        raise RunError(f"corrupt history '{f}': {e}") from None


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

    Raises:
        RunError: the directory holds another run (without ``resume``), or resume finds no
            checkpoint or a run of another preset.
    """
    if system not in SYSTEMS:
        raise RunError(f"argument 'system': expected one of {SYSTEMS}, got {system!r}")
    p = Path(path)
    ckpt = p / CHECKPOINT_FILE
    history = _History()
    if resume:
        old = read_run(p)
        if old.preset.name != preset.name:
            raise RunError(
                f"run '{p}' was trained with preset {old.preset.name!r}, not {preset.name!r}"
            )
        if not ckpt.is_file():
            raise RunError(f"run '{p}' has no {CHECKPOINT_FILE} to resume from")
        h = read_history(old)
        # The checkpoint's own history is authoritative: history.json may lag it by one
        # iteration if the run was killed between the two writes.
        try:
            done = Solution.load(ckpt).history
        except (CheckpointError, ValueError) as e:
            raise RunError(f"corrupt checkpoint '{ckpt}': {e}") from None
        history.iterations = [r.to_dict() for r in done]
        history.evaluations = [e for e in h["evaluations"] if e["iteration"] <= len(done)]
    else:
        if not force and ((p / RUN_FILE).exists() or ckpt.exists()):
            raise RunError(f"'{p}' already holds a run; use --resume, --force or another --out")
        p.mkdir(parents=True, exist_ok=True)
        for name in (CHECKPOINT_FILE, SOLUTION_FILE, HISTORY_FILE):
            (p / name).unlink(missing_ok=True)
    atomic_write_text(json.dumps(_run_json(system, preset), indent=1), p / RUN_FILE)

    problem = preset.problem()

    def callback(rec: IterationRecord) -> bool:
        history.iterations = [r for r in history.iterations if r["iteration"] < rec.iteration]
        history.iterations.append(rec.to_dict())
        if on_iteration is not None:
            on_iteration(rec, preset.solver.max_iterations)
        if preset.eval_every > 0 and rec.iteration % preset.eval_every == 0:
            t0 = time.perf_counter()
            sol = Solution.load(ckpt)
            res = evaluate_policy(_policy_from_solution(sol, preset), preset,
                                  episodes=preset.eval_episodes)
            m = res.metrics
            ev = EvaluationRecord(rec.iteration, m.n, m.success_rate, m.strict_success_rate,
                                  m.left_domain_rate, time.perf_counter() - t0)
            history.evaluations.append(ev.__dict__)
            if on_evaluation is not None:
                on_evaluation(ev)
        history.write(p / HISTORY_FILE)
        return False

    sol = solve(problem, preset.solver, callback=callback,
                resume=ckpt if resume else None, checkpoint=ckpt)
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
