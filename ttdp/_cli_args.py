"""The ``ttdp`` command line: its parser, argument types and one-line errors (no torch import)."""

from __future__ import annotations

import argparse
import math
import os
import sys

__all__ = [
    "UsageError",
    "Parser",
    "err",
    "positive_int",
    "bounded_int",
    "threads",
    "finite_float",
    "seconds",
    "path",
    "file_named",
    "nonneg_int",
    "MAX_SECONDS",
    "MAX_EPISODES",
    "MAX_SEED",
    "DTYPES",
    "SIMS",
    "build_parser",
]

DTYPES = ("float64", "float32")
MAX_EPISODES = 100_000
"""Largest ``--episodes`` / ``--eval-episodes`` (a million 50 s episodes would run for days)."""
MAX_SEED = 2**63 - 1
SIMS = ("model", "mujoco")
MAX_SECONDS = 3600.0
"""Longest ``simulate --seconds``; equals
``ttdp.systems.pusher_slider.rollout.MAX_EPISODE_SECONDS`` (not imported here so that
``--help`` does not import torch)."""


class UsageError(Exception):
    """A command-line argument has a value the command cannot use (exit code 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``ttdp: error: ...``, exit 2) instead of usage + error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        err(f"{message} (see '{self.prog} --help')")
        sys.exit(2)


def err(msg: str) -> None:
    """Print ``ttdp: error: MSG`` on one line to stderr."""
    line = " ".join(str(msg).split())  # one line, whatever the message held
    print(f"ttdp: error: {line}", file=sys.stderr)


def _min_int(lo: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < lo:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return v

    return parse


positive_int = _min_int(1, "a positive integer")
"""Argument type: an integer >= 1."""
nonneg_int = _min_int(0, "an integer >= 0")
"""Argument type: an integer >= 0."""


def bounded_int(lo: int, hi: int, what: str = ""):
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


def threads(text: str) -> int:
    # torch aborts (segfault) when asked for absurd thread counts: allow up to the CPU count.
    return bounded_int(1, os.cpu_count() or 1, " (at most the CPU count)")(text)


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def seconds(text: str) -> float:
    v = finite_float(text)
    if not 0 < v <= MAX_SECONDS:
        raise argparse.ArgumentTypeError(
            f"expected a number of seconds in (0, {MAX_SECONDS:g}], got {text!r}"
        )
    return v


def path(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return text


def file_named(suffix: str):
    def parse(text: str) -> str:
        path(text)
        if not text.lower().endswith(suffix) or len(os.path.basename(text)) <= len(suffix):
            raise argparse.ArgumentTypeError(f"expected a file name ending in {suffix}, got "
                                             f"{text!r}")
        return text

    return parse


def build_parser(extend_train=None) -> argparse.ArgumentParser:
    """The ``ttdp`` argument parser (all commands; builds without importing torch).

    Args:
        extend_train: optional ``f(train_subparser)`` that adds more ``train`` options (the
            generated ``--solver.*``, ``--params.*``, ... options, which need the configuration
            and so torch).
    """
    ap = Parser(
        prog="ttdp",
        description="Tensor-train dynamic programming for hybrid robot control (planar pushing).",
    )
    ap.add_argument("--version", action="store_true", help="print the version and exit")
    ap.add_argument("--threads", type=threads, default=1,
                    help="torch CPU threads (default 1: the work is many small kernels, and "
                         "extra threads mostly add contention)")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")

    t = sub.add_parser("train", help="train a policy by TT value iteration")
    t.add_argument("system", metavar="TASK",
                   help="a registered task: pusher, pendulum, cartpole, point_mass, hybrid_toy, "
                        "or any other folder of ttdp/systems")
    t.add_argument("--preset", default=None,
                   help="the task's training preset (default: the task's; pusher: quick)")
    t.add_argument("--out", type=path, required=True, metavar="RUN_DIR", help="run directory")
    t.add_argument("--resume", action="store_true", help="continue from RUN_DIR/checkpoint.pt")
    t.add_argument("--force", action="store_true",
                   help="replace a run already in RUN_DIR (its files are overwritten)")
    t.add_argument("--device", default=None, help="torch device, e.g. cpu or cuda")
    t.add_argument("--dtype", choices=DTYPES, default=None, help="float dtype of the TTs")
    t.add_argument("--iterations", type=positive_int, default=None,
                   help="override the preset's maximum number of iterations")
    t.add_argument("--eval-every", type=nonneg_int, default=None,
                   help="periodic evaluation every N iterations (0: never)")
    t.add_argument("--eval-episodes", type=bounded_int(1, MAX_EPISODES), default=None,
                   help="episodes of the periodic evaluation")
    t.add_argument("--quiet", action="store_true", help="no progress lines")
    if extend_train is not None:
        extend_train(t)

    e = sub.add_parser("evaluate", help="closed-loop success rates from seeded starts")
    e.add_argument("run", type=path, metavar="RUN_DIR")
    e.add_argument("--episodes", type=bounded_int(1, MAX_EPISODES), default=1000)
    e.add_argument("--set", dest="which", default=None,
                   help="initial-state set of the task (pusher: full (default) or central)")
    e.add_argument("--seed", type=bounded_int(0, MAX_SEED), default=None,
                   help="seed of the initial states (default: the set's fixed seed)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--sim", choices=SIMS, default="model",
                   help="simulator of the episodes: the quasi-static model or MuJoCo "
                        "(the 'mujoco' extra)")

    s = sub.add_parser("simulate", help="one closed-loop episode, drawn to PNG and/or GIF")
    s.add_argument("run", type=path, metavar="RUN_DIR")
    s.add_argument("--init", nargs="+", type=finite_float, metavar="V", required=True,
                   help="start: the pusher's block pose X Y THETA [m, m, rad]; other tasks: "
                        "the whole state")
    s.add_argument("--weight", action="store_true", help="off-centre added weight (spec 7b)")
    s.add_argument("--disturb", action="store_true", help="mid-run disturbance (spec 7c)")
    s.add_argument("--seconds", type=seconds, default=50.0,
                   help=f"episode length [s], at most {MAX_SECONDS:g}")
    s.add_argument("--gif", type=file_named(".gif"), default=None, help="write an animation here")
    s.add_argument("--png", type=file_named(".png"), default=None,
                   help="write a trajectory figure here")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--sim", choices=SIMS, default="model",
                   help="simulator: the quasi-static model or MuJoCo (drawn by MuJoCo's renderer)")

    x = sub.add_parser("experiments", help="the paper's results in simulation (report + figures)")
    x.add_argument("run", type=path, metavar="RUN_DIR")
    x.add_argument("--out", type=path, required=True, metavar="DIR")
    x.add_argument("--episodes", type=bounded_int(1, MAX_EPISODES), default=1000)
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
    b.add_argument("run", type=path, metavar="RUN_DIR", nargs="?", default=None,
                   help="a trained run (default: train the tiny preset in a temporary dir)")
    b.add_argument("--json", action="store_true")
    return ap
