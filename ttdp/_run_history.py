"""The history file of a run directory: per-iteration records and periodic evaluations.

``history.json`` is ``{"iterations": [IterationRecord.to_dict(), ...], "evaluations":
[EvaluationRecord fields, ...]}``, written atomically after every iteration; see
:mod:`ttdp.runs`.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, field
from pathlib import Path

from ._io import atomic_write_text
from .dp import IterationRecord

__all__ = ["EvaluationRecord", "HistoryFile", "parse_history"]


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
class HistoryFile:
    """The lists of ``history.json`` in memory."""

    iterations: list[dict] = field(default_factory=list)
    evaluations: list[dict] = field(default_factory=list)

    def write(self, path: Path) -> None:
        text = json.dumps({"iterations": self.iterations, "evaluations": self.evaluations},
                          indent=1)
        atomic_write_text(text, path)


_EVAL_FIELDS = {"iteration": int, "episodes": int, "success_rate": float,
                "strict_success_rate": float, "left_domain_rate": float, "seconds": float}


def _check_record(kind: str, i: int, r: object, fields: dict[str, type]) -> None:
    if not isinstance(r, dict):
        raise ValueError(f"{kind}[{i}] is not an object")
    for k, t in fields.items():
        v = r.get(k)
        ok = isinstance(v, numbers.Integral) if t is int else isinstance(v, numbers.Real)
        if not ok or isinstance(v, bool):
            raise ValueError(f"{kind}[{i}]: entry {k!r} must be a number, got {v!r}")


def parse_history(text: str) -> dict[str, list[dict]]:
    """Parse ``history.json`` text, checking every record.

    Every iteration record must parse as an :class:`~ttdp.dp.IterationRecord` (with a numeric
    ``iteration`` and ``total_seconds``), every evaluation record must hold the numeric fields
    of :class:`EvaluationRecord`.

    Returns:
        ``{"iterations": [...], "evaluations": [...]}``.

    Raises:
        ValueError, KeyError, TypeError: malformed JSON or records (the message says which).
    """
    d = json.loads(text)
    if not isinstance(d, dict):
        raise ValueError(f"expected a JSON object, got {type(d).__name__}")
    its, evs = d["iterations"], d["evaluations"]
    if not isinstance(its, list) or not isinstance(evs, list):
        raise ValueError("'iterations' and 'evaluations' must be lists")
    for i, r in enumerate(its):
        _check_record("iterations", i, r, {"iteration": int, "total_seconds": float})
        IterationRecord.from_dict(r)
    for i, r in enumerate(evs):
        _check_record("evaluations", i, r, _EVAL_FIELDS)
    return {"iterations": list(its), "evaluations": list(evs)}
