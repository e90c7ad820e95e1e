"""Checkpoint files of the solver: V and A TTs, iteration, config, history, RNG state.

One ``torch.save`` file written atomically (temp file, fsync, rename) holding only tensors,
lists, dicts, strings and numbers, so it loads with ``torch.load(weights_only=True)``. Layout
(format version 1)::

    {"format": "ttdp.dp", "version": 1, "kind": "checkpoint" | "solution",
     "iteration": k, "V": to_state(V), "A": to_state(A), "config": SolverConfig.to_dict(),
     "problem": Problem.identity(), "fingerprint": str, "history": [record dicts],
     "rng_state": uint8 tensor, "stop_reason": str | None, "sha256": "<hex>"}

``sha256`` is the content hash of all other entries (:func:`ttdp._io.save_versioned`), checked
on load (:func:`ttdp._io.read_versioned`): a corrupt byte that still unpickles fails with a
one-line :class:`CheckpointError` instead of loading other numbers. Files written before the
hash existed have no such entry and still load, unverified.

A solution file is a checkpoint of the final iterate with its stop reason, so a policy can be
loaded from either.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import torch

from .._io import PathLike, first_line, read_versioned, save_versioned
from ..tt.io import from_state, to_state
from ..tt.tensor import TT
from .config import SolverConfig
from .history import IterationRecord, SolveStop
from .problem import Problem

__all__ = [
    "Checkpoint",
    "CheckpointError",
    "ProblemMismatch",
    "save_checkpoint",
    "load_checkpoint",
    "check_compatible",
    "FORMAT",
    "VERSION",
]

FORMAT = "ttdp.dp"
VERSION = 1



class CheckpointError(ValueError):
    """A checkpoint or solution file is missing, unreadable, corrupt or of another format."""


class ProblemMismatch(ValueError):
    """A checkpoint or solution belongs to another problem (grids, name, params or order)."""


@dataclass
class Checkpoint:
    """The solver state after an iteration.

    Attributes:
        iteration: iterations completed (0: only the initial ``V^0, A^0``).
        V: value TT on the state grid (TT order). A: advantage TT on state + action grid.
        config: :meth:`SolverConfig.to_dict` of the run.
        problem: :meth:`Problem.identity` of the run.
        fingerprint: the problem's fingerprint.
        history: records of iterations ``1..iteration``.
        rng_state: state of the run's ``torch.Generator`` (seeds of later crosses and TTGO).
        stop_reason: set once the run has stopped.
        kind: ``"checkpoint"`` or ``"solution"``.
    """

    iteration: int
    V: TT
    A: TT
    config: dict
    problem: dict
    fingerprint: str
    history: list[IterationRecord] = field(default_factory=list)
    rng_state: torch.Tensor | None = None
    stop_reason: SolveStop | None = None
    kind: str = "checkpoint"


def save_checkpoint(ckpt: Checkpoint, path: PathLike) -> None:
    """Write ``ckpt`` to ``path`` atomically (an interrupted write leaves the old file)."""
    state = {
        "kind": ckpt.kind,
        "iteration": int(ckpt.iteration),
        "V": to_state(ckpt.V),
        "A": to_state(ckpt.A),
        "config": ckpt.config,
        "problem": ckpt.problem,
        "fingerprint": ckpt.fingerprint,
        "history": [r.to_dict() for r in ckpt.history],
        "rng_state": ckpt.rng_state.clone() if ckpt.rng_state is not None else None,
        "stop_reason": ckpt.stop_reason.value if ckpt.stop_reason is not None else None,
    }
    save_versioned(state, path, format=FORMAT, version=VERSION)


def load_checkpoint(
    path: PathLike,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> Checkpoint:
    """Read a checkpoint or solution file.

    Args:
        path: file written by :func:`save_checkpoint` (or ``Solution.save``).
        device, dtype: where and in which dtype to put the TTs (default: CPU, as stored).

    Raises:
        CheckpointError: missing file, unreadable, another format or version, corrupt TTs.
    """
    if dtype is not None and (not isinstance(dtype, torch.dtype) or not dtype.is_floating_point):
        raise TypeError(f"argument 'dtype': expected a floating torch.dtype, got {dtype!r}")
    p = os.fspath(path)
    state = read_versioned(path, format=FORMAT, version=VERSION, kind="solver",
                           label="checkpoint", error=CheckpointError)
    keys = ("kind", "iteration", "V", "A", "config", "problem", "fingerprint", "history")
    missing = [k for k in keys if k not in state]
    if missing:
        raise CheckpointError(f"checkpoint '{p}': missing entries {missing}")
    try:
        v = from_state(state["V"], device=device, dtype=dtype)
        a = from_state(state["A"], device=device, dtype=dtype)
        history = [IterationRecord.from_dict(d) for d in state["history"]]
        stop = SolveStop(state["stop_reason"]) if state.get("stop_reason") else None
        return Checkpoint(
            iteration=int(state["iteration"]),
            V=v,
            A=a,
            config=dict(state["config"]),
            problem=dict(state["problem"]),
            fingerprint=str(state["fingerprint"]),
            history=history,
            rng_state=state.get("rng_state"),
            stop_reason=stop,
            kind=str(state["kind"]),
        )
    except Exception as e:  # a corrupt file without a hash can fail anywhere in the parsing
        raise CheckpointError(f"checkpoint '{p}': corrupt content ({first_line(e)})") from e


def check_compatible(
    ckpt: Checkpoint, problem: Problem, config: SolverConfig, *, what: str = "checkpoint"
) -> None:
    """Raise if ``ckpt`` was made for another problem or an incompatible configuration.

    Raises:
        ProblemMismatch: fingerprints differ (the message names the differing entries).
        ConfigMismatch: a config field other than ``RESUME_FREE_FIELDS`` differs.
    """
    if ckpt.fingerprint != problem.fingerprint:
        mine = problem.identity()
        keys = set(mine) | set(ckpt.problem)
        diff = sorted(k for k in keys if mine.get(k) != ckpt.problem.get(k))
        raise ProblemMismatch(
            f"the {what} belongs to problem '{ckpt.problem.get('name')}' (fingerprint "
            f"{ckpt.fingerprint}), not to '{problem.name}' ({problem.fingerprint}); differing "
            f"entries: {diff}"
        )
    config.check_resumable(ckpt.config, what)

