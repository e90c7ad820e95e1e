"""The ``ttdp`` command: train, evaluate, simulate, run the paper's experiments, benchmark.

Torch and the library are imported inside the command handlers, so ``ttdp --help`` is fast.
Exit codes: 0 success, 1 a run directory or file is missing or corrupt (or another failure),
2 bad arguments; every error is one line ``ttdp: error: ...`` on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence

PRESETS = ("tiny", "quick", "paper")
DTYPES = ("float64", "float32")
MAX_EPISODES = 100_000
"""Largest ``--episodes`` / ``--eval-episodes`` (a million 50 s episodes would run for days)."""
MAX_SECONDS = 3600.0
"""Longest ``simulate --seconds``; equals ``ttdp.sim.rollout.MAX_EPISODE_SECONDS`` (not
imported here so that ``--help`` does not import torch)."""
MAX_SEED = 2**63 - 1
SIMS = ("model", "mujoco")


class UsageError(Exception):
    """A command-line argument has a value the command cannot use (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``ttdp: error: ...``, exit 2) instead of usage + error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        _err(f"{message} (see '{self.prog} --help')")
        sys.exit(2)


def _err(msg: str) -> None:
    line = " ".join(str(msg).split())  # one line, whatever the message held
    print(f"ttdp: error: {line}", file=sys.stderr)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _bounded_int(lo: int, hi: int, what: str = ""):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{lo}, {hi}]{what}, got {text!r}"
            )
        return v

    return parse


def _threads(text: str) -> int:
    # torch aborts (segfault) when asked for absurd thread counts: allow up to the CPU count.
    return _bounded_int(1, os.cpu_count() or 1, " (at most the CPU count)")(text)


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _seconds(text: str) -> float:
    v = _finite_float(text)
    if not 0 < v <= MAX_SECONDS:
        raise argparse.ArgumentTypeError(
            f"expected a number of seconds in (0, {MAX_SECONDS:g}], got {text!r}"
        )
    return v


def _path(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return text


def _file(suffix: str):
    def parse(text: str) -> str:
        _path(text)
        if not text.lower().endswith(suffix) or len(os.path.basename(text)) <= len(suffix):
            raise argparse.ArgumentTypeError(f"expected a file name ending in {suffix}, got "
                                             f"{text!r}")
        return text

    return parse


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return v


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="ttdp",
        description="Tensor-train dynamic programming for hybrid robot control (planar pushing).",
    )
    ap.add_argument("--version", action="store_true", help="print the version and exit")
    ap.add_argument("--threads", type=_threads, default=1,
                    help="torch CPU threads (default 1: the work is many small kernels, and "
                         "extra threads mostly add contention)")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    t = sub.add_parser("train", help="train a policy by TT value iteration")
    t.add_argument("system", choices=["pusher"], help="the control problem")
    t.add_argument("--preset", choices=PRESETS, default="quick", help="training preset")
    t.add_argument("--out", type=_path, required=True, metavar="RUN_DIR", help="run directory")
    t.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    t.add_argument("--force", action="store_true",
                   help="replace a run already in RUN_DIR (its files are overwritten)")
    t.add_argument("--device", default=None, help="torch device, e.g. cpu or cuda")
    t.add_argument("--dtype", choices=DTYPES, default=None, help="float dtype of the TTs")
    t.add_argument("--iterations", type=_positive_int, default=None,
                   help="override the preset's maximum number of iterations")
    t.add_argument("--eval-every", type=_nonneg_int, default=None,
                   help="periodic evaluation every N iterations (0: never)")
    t.add_argument("--eval-episodes", type=_bounded_int(1, MAX_EPISODES), default=None,
                   help="episodes of the periodic evaluation")
    t.add_argument("--quiet", action="store_true", help="no progress lines")

    e = sub.add_parser("evaluate", help="closed-loop success rates from seeded starts")
    e.add_argument("run", type=_path, metavar="RUN_DIR")
    e.add_argument("--episodes", type=_bounded_int(1, MAX_EPISODES), default=1000)
    e.add_argument("--set", dest="which", choices=["central", "full"], default="full")
    e.add_argument("--seed", type=_bounded_int(0, MAX_SEED), default=None,
                   help="seed of the initial states (default: the set's fixed seed)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--sim", choices=SIMS, default="model",
                   help="simulator of the episodes: the quasi-static model or MuJoCo "
                        "(the 'mujoco' extra)")

    s = sub.add_parser("simulate", help="one closed-loop episode, drawn to PNG and/or GIF")
    s.add_argument("run", type=_path, metavar="RUN_DIR")
    s.add_argument("--init", nargs=3, type=_finite_float, metavar=("X", "Y", "THETA"),
                   required=True,
                   help="initial block pose [m, m, rad]")
    s.add_argument("--weight", action="store_true", help="off-centre added weight (spec 7b)")
    s.add_argument("--disturb", action="store_true", help="mid-run disturbance (spec 7c)")
    s.add_argument("--seconds", type=_seconds, default=50.0,
                   help=f"episode length [s], at most {MAX_SECONDS:g}")
    s.add_argument("--gif", type=_file(".gif"), default=None, help="write an animation here")
    s.add_argument("--png", type=_file(".png"), default=None,
                   help="write a trajectory figure here")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--sim", choices=SIMS, default="model",
                   help="simulator: the quasi-static model or MuJoCo (drawn by MuJoCo's renderer)")

    x = sub.add_parser("experiments", help="the paper's results in simulation (report + figures)")
    x.add_argument("run", type=_path, metavar="RUN_DIR")
    x.add_argument("--out", type=_path, required=True, metavar="DIR")
    x.add_argument("--episodes", type=_bounded_int(1, MAX_EPISODES), default=1000)
    x.add_argument("--no-baseline", action="store_true",
                   help="skip the feedback-baseline comparison (faster)")

    o = sub.add_parser("export", help="write a run's policy as a deployable file (.ttdp or ONNX)")
    o.add_argument("run", metavar="RUN_DIR")
    o.add_argument("--out", required=True, metavar="FILE", help="target file")
    o.add_argument("--format", dest="fmt", choices=["ttdp", "onnx"], default="ttdp",
                   help="ttdp: safetensors + JSON policy file for ttdp.runtime (default); "
                        "onnx: an ONNX model for onnxruntime (needs the 'onnx' extra)")
    o.add_argument("--dtype", choices=DTYPES, default=None,
                   help="stored dtype (default: as trained for ttdp, float32 for onnx)")
    o.add_argument("--json", action="store_true", help="print one JSON object")

    b = sub.add_parser("bench", help="time per iteration, policy latency and memory of a run")
    b.add_argument("run", type=_path, metavar="RUN_DIR", nargs="?", default=None,
                   help="a trained run (default: train the tiny preset in a temporary dir)")
    b.add_argument("--json", action="store_true")
    return ap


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


def _cmd_train(a: argparse.Namespace) -> int:
    import dataclasses

    from .presets import get_train_preset
    from .runs import RunError, read_history, read_run, train

    preset = get_train_preset(a.preset)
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
        preset = preset.with_solver(**changes)
    if a.eval_every is not None:
        preset = dataclasses.replace(preset, eval_every=a.eval_every)
    if a.eval_episodes is not None:
        preset = dataclasses.replace(preset, eval_episodes=a.eval_episodes)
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
        g = preset.grids
        print(f"training pusher, preset {preset.name!r}: state grid {g.state.shape}, action grid "
              f"{g.action.shape}, up to {preset.solver.max_iterations} iterations -> {a.out}",
              flush=True)
    sol = train(a.out, preset, resume=a.resume, force=a.force, on_iteration=on_it,
                on_evaluation=on_ev)
    if not a.quiet:
        print(f"done: {sol.iterations} iterations, stop reason {sol.stop_reason.value}, "
              f"{time.perf_counter() - t_start:.1f} s; solution in {a.out}/solution.pt")
    return 0


def _metrics_dict(res) -> dict:
    d = res.metrics.as_dict()
    d["episodes_left_domain"] = int(res.left_domain.sum())
    return d


def _cmd_evaluate(a: argparse.Namespace) -> int:
    from .deploy import load_runtime
    from .runs import evaluate_policy

    if _mujoco_missing(a):
        return 2
    policy, run = load_runtime(a.run)
    t0 = time.perf_counter()
    res = evaluate_policy(policy, run.preset, episodes=a.episodes, which=a.which, seed=a.seed,
                          sim=a.sim)
    d = {"run": str(run.path), "preset": run.preset.name, "set": a.which, "seed": a.seed,
         "sim": a.sim,
         **_metrics_dict(res), "seconds": time.perf_counter() - t0}
    if a.json:
        print(json.dumps(_finite(d)))
        return 0
    print(f"{d['n']} episodes, set {a.which!r}, preset {run.preset.name!r}, simulator {a.sim!r} "
          f"({d['seconds']:.1f} s)")
    print(f"  success (primary: |x|,|y| <= 3 cm, |theta| <= 15 deg): "
          f"{100 * d['success_rate']:.1f}%")
    print(f"  success (strict: ||(x,y)|| <= 2 cm, |theta| <= 0.1 rad): "
          f"{100 * d['strict_success_rate']:.1f}%")
    print(f"  final position error: median {100 * d['position_error_median']:.2f} cm, "
          f"p95 {100 * d['position_error_p95']:.2f} cm")
    print(f"  final angle error: median {d['theta_error_median']:.3f} rad, "
          f"p95 {d['theta_error_p95']:.3f} rad")
    print(f"  time to reach: median {d['entry_time_median']:.1f} s, "
          f"p95 {d['entry_time_p95']:.1f} s")
    print(f"  left the domain: {d['episodes_left_domain']} episodes")
    return 0


def _mujoco_missing(a: argparse.Namespace) -> bool:
    import importlib.util

    if a.sim == "mujoco" and importlib.util.find_spec("mujoco") is None:
        _err("--sim mujoco needs the 'mujoco' extra: pip install -c constraints.txt -e '.[mujoco]'")
        return True
    return False


def _finite(d: dict) -> dict:
    import math

    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _cmd_simulate(a: argparse.Namespace) -> int:
    from .deploy import load_runtime
    from .episodes import simulate_episode

    if _mujoco_missing(a):
        return 2
    if a.sim == "mujoco":
        from .mujoco_runs import simulate_episode_mujoco as simulate_episode
    policy, run = load_runtime(a.run)
    p = run.preset.params
    (xlo, xhi), (ylo, yhi) = p.s_x_bounds, p.s_y_bounds
    if not (xlo <= a.init[0] <= xhi and ylo <= a.init[1] <= yhi):
        raise UsageError(f"argument --init: block position ({a.init[0]}, {a.init[1]}) is outside "
                         f"the domain x in [{xlo}, {xhi}], y in [{ylo}, {yhi}] [m]")
    out = simulate_episode(policy, run.preset, tuple(a.init), weight=a.weight, disturb=a.disturb,
                           seconds=a.seconds, gif=a.gif, png=a.png)
    if a.json:
        print(json.dumps(_finite(out)))
    else:
        print(f"final error: x {100 * out['x_err']:.2f} cm, y {100 * out['y_err']:.2f} cm, "
              f"theta {out['theta_err']:.3f} rad; success {out['success']}; face switches "
              f"{out['switches']}")
        for k in ("png", "gif"):
            if out.get(k):
                print(f"wrote {out[k]}")
    return 0


def _cmd_experiments(a: argparse.Namespace) -> int:
    from ._io import remove_stale_temp_files
    from .experiments import run_experiments
    from .runs import load_policy

    policy, run = load_policy(a.run)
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
        _err(str(exc))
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
    ap = _parser()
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
        _err(str(exc))
        return 2
    except RunError as exc:
        _err(str(exc))
        return 1
    except KeyboardInterrupt:
        _err("interrupted (the last finished iteration is in the checkpoint; use --resume)")
        return 130
    except MemoryError:
        _err("out of memory (try fewer --episodes or a smaller preset)")
        return 1
    except Exception as exc:  # the contract is one line and exit 1, never a traceback
        _err(f"{type(exc).__name__}: {_first_line(exc)}")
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
