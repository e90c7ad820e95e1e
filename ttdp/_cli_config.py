"""Command-line options generated from :class:`ttdp.dp.SolverConfig`: one ``--solver.PATH`` per
leaf field (``--solver.value.eps 1e-4``, ``--solver.ttgo.k 20``, ``--solver.n_v 3``), with the
preset's value as the listed default. Imports torch (the config does): built only for ``train``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

__all__ = ["add_solver_options", "solver_from_options"]

# Fields the solver sets itself on every call (one seed stream, one dtype/device/batch bound):
# an option for them would change nothing.
_SET_BY_SOLVER = frozenset(
    f"{part}.{name}" for part in ("value", "advantage")
    for name in ("seed", "max_batch", "dtype", "device")
) | {"ttgo.seed"}
PREFIX = "solver."


def _parse_like(default: Any):
    """An argparse type that reads a value of the kind of ``default``."""

    def parse(text: str) -> Any:
        t = text.strip()
        if isinstance(default, bool):
            low = t.lower()
            if low in ("true", "1", "yes"):
                return True
            if low in ("false", "0", "no"):
                return False
            raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
        if t.lower() == "none":
            return None
        if isinstance(default, int):
            try:
                return int(t)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if isinstance(default, float) or default is None:
            try:
                v = int(t) if default is None and t.lstrip("-").isdigit() else float(t)
            except ValueError:
                if default is None:
                    return t
                raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
            if isinstance(v, float) and math.isnan(v):
                raise argparse.ArgumentTypeError(f"expected a number, got {text!r}")
            return v
        return t

    return parse


def add_solver_options(parser: argparse.ArgumentParser, defaults: dict[str, Any],
                       where: str) -> None:
    """Add ``--solver.PATH`` for every leaf of ``defaults`` (a ``SolverConfig.to_dict()``).

    Args:
        parser: the ``train`` subparser.
        defaults: the configuration whose values the help lists.
        where: what those values are, for the group title (e.g. "preset 'quick' of pusher").
    """
    group = parser.add_argument_group(
        f"solver configuration (every field of SolverConfig; defaults: {where})")
    from .dp.config import flatten

    for key, value in flatten(defaults).items():
        if key in _SET_BY_SOLVER:
            continue
        group.add_argument(f"--{PREFIX}{key}", dest=PREFIX + key, default=None,
                           type=_parse_like(value), metavar="V", help=f"(default: {value!r})")


def solver_from_options(base: Any, ns: argparse.Namespace) -> tuple[Any, list[str]]:
    """``base`` (a ``SolverConfig``) with the ``--solver.PATH`` options given in ``ns``.

    Returns:
        The new configuration (validated) and the options that were given.

    Raises:
        ValueError / TypeError: from the configuration's own checks (the message names the
            field).
    """
    d = base.to_dict()
    given = []
    for dest, v in vars(ns).items():
        if not dest.startswith(PREFIX) or v is None:
            continue
        *parents, leaf = dest[len(PREFIX):].split(".")
        node = d
        for p in parents:
            node = node[p]
        node[leaf] = v
        given.append(f"--{dest}")
    return type(base).from_dict(d), given
