"""Progress records of a solve: one :class:`IterationRecord` per iteration, the stop reason,
and JSON/CSV export of the history."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any

from .._io import atomic_write_text

__all__ = [
    "IterationRecord",
    "SolveStop",
    "PHASES",
    "history_to_json",
    "history_to_csv",
    "save_history",
    "load_history",
]

# Phases timed and counted per iteration. "policy": TTGO argmax of A^{k-1} at the states the
# value crosses ask for; "value": the n_v value crosses (without the policy part);
# "advantage": the advantage cross and the blending.
PHASES = ("policy", "value", "advantage")


class SolveStop(str, Enum):
    """Why :func:`ttdp.dp.solve` (or :func:`ttdp.dp.dense_value_iteration`) stopped.

    Named apart from :class:`ttdp.tt.StopReason`, which says why one cross stopped.
    """

    CONVERGED = "converged"  # delta <= delta_max
    MAX_ITERATIONS = "max_iterations"
    CALLBACK = "callback"  # the progress callback returned True
    INACCURATE = "inaccurate"  # a cross ended far above its eps; the previous iterate is kept


@dataclass(frozen=True)
class IterationRecord:
    """What one iteration of the solver did.

    Attributes:
        iteration: ``k`` (1-based).
        delta: ``||V^k - V^{k-1}|| / ||V^{k-1}||`` (``inf`` when ``V^{k-1} = 0``).
        ranks_v: TT ranks of ``V^k``, ``(1, r_1, ..., 1)``.
        ranks_a: TT ranks of ``A^k``.
        evaluations: per phase: ``"policy"`` states argmaxed by TTGO, ``"value"`` and
            ``"advantage"`` function evaluations requested by the crosses.
        seconds: wall time per phase (same keys).
        total_seconds: wall time of the whole iteration (checkpoint included).
        value_mean: mean of ``V^k`` over the grid.
        cross_error_v: validation error estimate of the last value cross (``nan`` if none).
        cross_error_a: validation error estimate of the advantage cross.
        sweeps_v: cross sweeps of the ``n_v`` value updates. sweeps_a: of the advantage fit.
        stop_v: why the last value cross stopped (a :class:`ttdp.tt.StopReason` value, e.g.
            ``"converged"``, ``"max_rank"``; ``None`` in records written before it was kept).
        stop_a: why the advantage cross stopped.
    """

    iteration: int
    delta: float
    ranks_v: tuple[int, ...]
    ranks_a: tuple[int, ...]
    evaluations: dict[str, int] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    total_seconds: float = 0.0
    value_mean: float = float("nan")
    cross_error_v: float = float("nan")
    cross_error_a: float = float("nan")
    sweeps_v: int = 0
    sweeps_a: int = 0
    stop_v: str | None = None
    stop_a: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (non-finite floats as strings ``"inf"``, ``"nan"``)."""
        d = asdict(self)
        d["ranks_v"] = list(self.ranks_v)
        d["ranks_a"] = list(self.ranks_a)
        return _encode(d)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IterationRecord:
        """Inverse of :meth:`to_dict`."""
        d = _decode(dict(d))
        d["ranks_v"] = tuple(int(r) for r in d["ranks_v"])
        d["ranks_a"] = tuple(int(r) for r in d["ranks_a"])
        return cls(**d)

    def summary(self) -> str:
        """One line for a log: iteration, delta, max ranks, evaluations, seconds."""
        ev = sum(self.evaluations.values())
        return (
            f"it {self.iteration:4d}  delta {self.delta:.3e}  rank V {max(self.ranks_v):3d}  "
            f"rank A {max(self.ranks_a):3d}  evals {ev:>10,d}  {self.total_seconds:7.2f} s"
        )


def _encode(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    if isinstance(x, dict):
        return {k: _encode(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_encode(v) for v in x]
    return x


def _decode(x: Any) -> Any:
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    if isinstance(x, dict):
        return {k: _decode(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_decode(v) for v in x]
    return x


def history_to_json(history: Sequence[IterationRecord]) -> str:
    """The history as JSON text (a list of record dicts)."""
    return json.dumps([r.to_dict() for r in history], indent=1)


def _flat(r: IterationRecord) -> dict[str, Any]:
    row: dict[str, Any] = {
        "iteration": r.iteration,
        "delta": r.delta,
        "max_rank_v": max(r.ranks_v),
        "max_rank_a": max(r.ranks_a),
        "ranks_v": " ".join(map(str, r.ranks_v)),
        "ranks_a": " ".join(map(str, r.ranks_a)),
    }
    for ph in PHASES:
        row[f"evals_{ph}"] = r.evaluations.get(ph, 0)
    for ph in PHASES:
        row[f"seconds_{ph}"] = r.seconds.get(ph, 0.0)
    row.update(
        total_seconds=r.total_seconds, value_mean=r.value_mean, cross_error_v=r.cross_error_v,
        cross_error_a=r.cross_error_a, sweeps_v=r.sweeps_v, sweeps_a=r.sweeps_a,
        stop_v=r.stop_v or "", stop_a=r.stop_a or "",
    )
    return row


def history_to_csv(history: Sequence[IterationRecord]) -> str:
    """The history as CSV text, one row per iteration (ranks space-separated)."""
    buf = io.StringIO()
    rows = [_flat(r) for r in history]
    cols = list(rows[0]) if rows else list(_flat(IterationRecord(0, 0.0, (1,), (1,))))
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def save_history(history: Sequence[IterationRecord], path: str | os.PathLike) -> None:
    """Write the history atomically as ``.json`` or ``.csv`` (by the file suffix)."""
    p = os.fspath(path)
    if p.endswith(".json"):
        atomic_write_text(history_to_json(history), p)
    elif p.endswith(".csv"):
        atomic_write_text(history_to_csv(history), p)
    else:
        raise ValueError(f"argument 'path': expected a .json or .csv file, got {p!r}")


def load_history(path: str | os.PathLike) -> list[IterationRecord]:
    """Read a history written by :func:`save_history` with a ``.json`` suffix."""
    with open(path, encoding="utf-8") as f:
        return [IterationRecord.from_dict(d) for d in json.load(f)]
