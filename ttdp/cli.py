"""The ``ttdp`` command: train, evaluate, simulate, run the paper's experiments, benchmark.

Torch and the library are imported inside the command handlers, so ``ttdp --help`` is fast.
Exit codes: 0 success, 1 a run directory or file is missing or corrupt (or another failure),
2 bad arguments; every error is one line ``ttdp: error: ...`` on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

from ._cli_args import MAX_SECONDS, UsageError, build_parser, err

__all__ = ["main", "MAX_SECONDS"]


# --------------------------------------------------------------------------------------------
def _progress_line(rec, cap: int, t_start: float, done_before: int) -> str:
    from .runs import format_eta

    k = rec.iteration
    ran = k - done_before
    per_it = (time.perf_counter() - t_start) / max(ran, 1)
    eta = format_eta(per_it * max(cap - k, 0))
    evals = sum(rec.evaluations.values())
    return (
        f"[it {k:3d}/{cap}] delta {rec.delta:9.3e}  rank V {max(rec.ranks_v):3d}  "
        f"rank A {max(rec.ranks_a):3d}  evals {evals:>10,d}  {rec.total_seconds:6.1f} s/it  "
        f"ETA <= {eta}"
    )


def _task_and_preset(system: str, name: str | None):
    from .systems import get_task

    try:
        task = get_task(system)
        return task, (name or task.default_preset), task.preset(name)
    except ValueError as exc:
        raise UsageError(_first_line(exc)) from None


class _QuietParser(argparse.ArgumentParser):
    """A parser that raises instead of printing usage (for peeking at the task and preset)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ValueError(message)


def _config_options(argv: list[str]):
    """``train``'s generated options (``--solver.value.eps``, ``--params.mu_p``, ...: every
    scalar field of the task's preset), listing the values of the preset named on the command
    line (or of the task's default preset; SolverConfig's own fields without a task)."""

    def extend(t: argparse.ArgumentParser) -> None:
        from ._cli_config import add_config_options
        from .dp import SolverConfig

        pre = _QuietParser(add_help=False)
        pre.add_argument("system", nargs="?")
        pre.add_argument("--preset", default=None)
        try:
            known, _ = pre.parse_known_args(argv[argv.index("train") + 1:])
        except ValueError:  # the real parser reports it
            known = argparse.Namespace(system=None, preset=None)
        if known.system:
            try:
                task, name, preset = _task_and_preset(known.system, known.preset)
                add_config_options(t, preset, f"preset {name!r} of task {task.name!r}")
                return
            except UsageError:
                pass  # reported when the command runs
        add_config_options(t, SolverConfig(), "SolverConfig's own (no task named)",
                           prefix="solver.")

    return extend


def _cmd_train(a: argparse.Namespace) -> int:
    import dataclasses

    from .runs import RunError, read_history, read_run, train

    task, name, preset = _task_and_preset(a.system, a.preset)
    if a.resume:
        # A resumed run goes on with its own configuration, not the preset of that name in
        # code (which may have been retuned since); the options below apply on top of it.
        try:
            old = read_run(a.out)
            if old.system == task.name and old.preset_name == name:
                preset = old.preset
        except RunError:
            pass  # train() reports what is wrong with the directory
    changes: dict = {}
    if a.device is not None:
        import torch

        try:
            # A real computation and copy back: 'meta' or a missing backend fail here, not
            # minutes into training.
            ok = float((torch.ones(1, device=a.device) + 1).cpu()) == 2.0
        except Exception as exc:  # RuntimeError, AssertionError, NotImplementedError, ...
            raise UsageError(f"argument --device: {a.device!r} is not usable "
                             f"({_first_line(exc)})") from None
        if not ok:
            raise UsageError(f"argument --device: {a.device!r} computes wrong results")
        changes["device"] = a.device
    if a.dtype is not None:
        changes["dtype"] = a.dtype
    if a.iterations is not None:
        changes["max_iterations"] = a.iterations
    if changes:
        preset = dataclasses.replace(preset, solver=preset.solver.replace(**changes))
    from ._cli_config import DEST_PREFIX, config_from_options

    try:
        preset, _ = config_from_options(preset, a)
    except (ValueError, TypeError, KeyError) as exc:
        opts = [f"--{k[len(DEST_PREFIX):]}" for k, v in vars(a).items()
                if k.startswith(DEST_PREFIX) and v is not None]
        raise UsageError(f"argument {', '.join(opts)}: {_first_line(exc)}") from None
    for flag, field in (("eval_every", "eval_every"), ("eval_episodes", "eval_episodes")):
        if getattr(a, flag) is not None:
            if not hasattr(preset, field):
                raise UsageError(f"argument --{flag.replace('_', '-')}: the presets of task "
                                 f"{task.name!r} have no periodic evaluation")
            preset = dataclasses.replace(preset, **{field: getattr(a, flag)})
    done_before = 0
    if a.resume:
        try:  # only for the ETA; train() itself recovers a damaged history
            done_before = len(read_history(read_run(a.out))["iterations"])
        except RunError:
            pass
    t_start = time.perf_counter()

    def on_it(rec, cap):
        if not a.quiet:
            print(_progress_line(rec, cap, t_start, done_before), flush=True)

    def on_ev(ev):
        if not a.quiet:
            print(
                f"          eval after it {ev.iteration}: success {100 * ev.success_rate:.1f}%  "
                f"strict {100 * ev.strict_success_rate:.1f}%  left domain "
                f"{100 * ev.left_domain_rate:.1f}%  ({ev.episodes} episodes, {ev.seconds:.1f} s)",
                flush=True,
            )

    if not a.quiet:
        prob = task.make_problem(preset)
        print(f"training {task.name}, preset {name!r}: state grid {prob.state_grid.shape}, "
              f"action grid {prob.action_grid.shape}, up to {preset.solver.max_iterations} "
              f"iterations -> {a.out}", flush=True)
    sol = train(a.out, preset, system=task.name, preset_name=name, resume=a.resume,
                force=a.force, on_iteration=on_it, on_evaluation=on_ev)
    if not a.quiet:
        print(f"done: {sol.iterations} iterations, stop reason {sol.stop_reason.value}, "
              f"{time.perf_counter() - t_start:.1f} s; solution in {a.out}/solution.pt")
    return 0


def _run_policy(path: str):
    """The run's feedback law: the lean runtime where the task offers it (exact argmax over the
    action grid), else the solver's TTGO policy."""
    from .runs import load_policy, read_run

    if read_run(path).task.runtime_projection is not None:
        from .deploy import load_runtime

        return load_runtime(path)
    return load_policy(path)


def _cmd_evaluate(a: argparse.Namespace) -> int:
    from .runs import evaluate_run
    from .systems import get_task, task_names

    if _mujoco_missing(a):
        return 2
    known = sorted({w for t in task_names() for w in get_task(t).initial_sets})
    if a.which is not None and a.which not in known:  # before the run is read: exit 2 first
        raise UsageError(f"argument --set: expected one of {known}, got {a.which!r}")
    policy, run = _run_policy(a.run)
    task = run.task
    which = a.which or task.initial_sets[0]
    if which not in task.initial_sets:
        raise UsageError(f"argument --set: task {task.name!r} has the sets "
                         f"{list(task.initial_sets)}, got {which!r}")
    if a.sim != "model" and task.evaluate is None:
        raise UsageError(f"argument --sim: task {task.name!r} is evaluated on its own model only")
    t0 = time.perf_counter()
    ev = evaluate_run(policy, run, episodes=a.episodes, which=which, seed=a.seed, sim=a.sim)
    d = {"run": str(run.path), "preset": run.preset_name, "set": which, "seed": a.seed,
         "sim": a.sim, **ev.metrics, "seconds": time.perf_counter() - t0}
    if a.json:
        print(json.dumps(_finite(d)))
        return 0
    print(f"{ev.episodes} episodes, set {which!r}, preset {run.preset_name!r}, simulator "
          f"{a.sim!r} ({d['seconds']:.1f} s)")
    for line in ev.lines:
        print(line)
    return 0


def _mujoco_missing(a: argparse.Namespace) -> bool:
    import importlib.util

    if a.sim == "mujoco" and importlib.util.find_spec("mujoco") is None:
        err("--sim mujoco needs the 'mujoco' extra: pip install -c constraints.txt -e '.[mujoco]'")
        return True
    return False


def _finite(d: dict) -> dict:
    import math

    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _cmd_simulate(a: argparse.Namespace) -> int:
    from .systems.rollout import simulate_task
    from .systems.task import InitError

    if _mujoco_missing(a):
        return 2
    policy, run = _run_policy(a.run)
    task = run.task
    options = {k: True for k in ("weight", "disturb") if getattr(a, k)}
    if task.simulate is None:
        bad = [f"--{k}" for k in options] + (["--gif"] if a.gif else [])
        bad += ["--sim"] if a.sim != "model" else []
        if bad:
            raise UsageError(f"task {task.name!r} does not take {', '.join(bad)}")
    try:
        if a.sim == "mujoco":
            from .mujoco_runs import simulate_episode_mujoco

            out = simulate_episode_mujoco(policy, run.preset, tuple(a.init), seconds=a.seconds,
                                          gif=a.gif, png=a.png, **options)
        else:
            out = simulate_task(task, policy, run.preset, tuple(a.init), seconds=a.seconds,
                                gif=a.gif, png=a.png, **options)
    except InitError as exc:
        raise UsageError(str(exc)) from None
    summary = out.pop("summary", "")
    if a.json:
        print(json.dumps(_finite(out)))
    else:
        print(summary)
        for k in ("png", "gif"):
            if out.get(k):
                print(f"wrote {out[k]}")
    return 0


def _cmd_experiments(a: argparse.Namespace) -> int:
    from ._io import remove_stale_temp_files
    from .experiments import PAPER_TASKS, run_experiments
    from .runs import load_policy

    policy, run = load_policy(a.run)
    if run.task.name not in PAPER_TASKS:
        raise UsageError(f"'experiments' reproduces the paper's results of task(s) "
                         f"{list(PAPER_TASKS)}; run '{a.run}' is task {run.task.name!r}")
    remove_stale_temp_files(a.out)  # left by a killed earlier run into the same directory
    report = run_experiments(policy, run, a.out, episodes=a.episodes,
                             baseline=not a.no_baseline)
    print(report.markdown)
    print(f"wrote {report.path}")
    return 0


def _cmd_bench(a: argparse.Namespace) -> int:
    from .experiments import bench_run

    rep = bench_run(a.run)
    if a.json:
        print(json.dumps(_finite(rep)))
    else:
        for k, v in rep.items():
            print(f"{k:32s} {v}")
    return 0


def _cmd_export(a: argparse.Namespace) -> int:
    from .deploy import export_run

    dtype = None
    if a.dtype is not None:
        import torch

        dtype = getattr(torch, a.dtype)
    try:
        rep = export_run(a.run, a.out, fmt=a.fmt, dtype=dtype)
    except ImportError as exc:
        err(str(exc))
        return 2
    if a.json:
        print(json.dumps(rep))
    else:
        print(f"wrote {rep['path']} ({rep['format']}, {rep['dtype']}, {rep['bytes'] / 1e6:.2f} MB, "
              f"method {rep['method']})")
    return 0


_COMMANDS = {
    "train": _cmd_train,
    "evaluate": _cmd_evaluate,
    "simulate": _cmd_simulate,
    "experiments": _cmd_experiments,
    "bench": _cmd_bench,
    "export": _cmd_export,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ttdp`` command; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # The generated options of train come from the configuration (torch): only for train.
    ap = build_parser(_config_options(argv) if "train" in argv else None)
    a = ap.parse_args(argv)
    if a.version:
        from . import __version__

        print(__version__)
        return 0
    if a.command is None:
        ap.print_help()
        return 2
    import warnings

    import torch

    from .runs import RunError

    torch.set_num_threads(a.threads)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return _COMMANDS[a.command](a)
    except UsageError as exc:
        err(str(exc))
        return 2
    except RunError as exc:
        err(str(exc))
        return 1
    except KeyboardInterrupt:
        err("interrupted (the last finished iteration is in the checkpoint; use --resume)")
        return 130
    except MemoryError:
        err("out of memory (try fewer --episodes or a smaller preset)")
        return 1
    except Exception as exc:  # the contract is one line and exit 1, never a traceback
        err(f"{type(exc).__name__}: {_first_line(exc)}")
        return 1
    finally:
        warnings.showwarning = old_show


def _first_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    text = " ".join(str(message).split())
    print(f"ttdp: warning: {text}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
