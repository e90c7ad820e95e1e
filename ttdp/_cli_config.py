"""Command-line options generated from a task's preset: one ``--PATH`` per scalar field of the
preset's dataclass tree (``--solver.value.eps 1e-4``, ``--solver.ttgo.k 20``,
``--params.mu_p 0.2``, ``--gamma 0.95``, ``--n_theta 41``), with the preset's value as the
listed default. Nothing here names a system or a field: the options follow the dataclasses
(:func:`ttdp._config_json.leaves`), so a field added to a configuration gets its option. Imports
torch (the configuration does): built only for ``train``.
"""

from __future__ import annotations

import argparse
import enum
import typing
from typing import Any

from ._config_json import Leaf, format_leaf, leaves, parse_leaf, with_leaves

__all__ = ["add_config_options", "config_from_options", "DEST_PREFIX"]

DEST_PREFIX = "config:"
"""Namespace attributes of the generated options are ``DEST_PREFIX + path``."""

# Fields of each cross that the solver sets itself on every call (one seed stream, one
# dtype/device/batch bound): an option for them would change nothing.
_SET_BY_SOLVER = frozenset(
    f"solver.{part}.{name}" for part in ("value", "advantage")
    for name in ("seed", "max_batch", "dtype", "device")
) | {"solver.ttgo.seed"}
# Preset fields that ``train`` already sets through its own options (--eval-every, ...).
_OWN_OPTIONS = frozenset({"eval_every", "eval_episodes"})


def _arg_type(leaf: Leaf):
    def parse(text: str) -> Any:
        try:
            return parse_leaf(leaf.hint, text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


def _metavar(hint: Any) -> str:
    args = typing.get_args(hint)
    if typing.get_origin(hint) is typing.Literal:
        return "{" + ",".join(str(a) for a in args) + "}"
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return "{" + ",".join(str(m.value) for m in hint) + "}"
    if typing.get_origin(hint) is tuple:
        n = len(args) if Ellipsis not in args else 2
        return ",".join(["V"] * n) + (",..." if Ellipsis in args else "")
    return "V"


def add_config_options(parser: argparse.ArgumentParser, config: Any, where: str, *,
                       prefix: str = "") -> list[str]:
    """Add ``--PATH`` for every scalar field of ``config`` (a preset, or a bare
    ``SolverConfig`` with ``prefix="solver."``), in two help groups: the solver's fields and
    the rest of the task's configuration.

    Args:
        parser: the ``train`` subparser.
        config: the configuration whose values the help lists.
        where: what those values are, for the group titles (e.g. "preset 'quick' of pusher").
        prefix: path prefix of the fields of ``config``.

    Returns:
        The option strings added.
    """
    solver = parser.add_argument_group(
        f"solver configuration (every field of SolverConfig; defaults: {where})")
    task = None
    added = []
    for leaf in leaves(config, prefix):
        opt = f"--{leaf.path}"
        if (leaf.path in _SET_BY_SOLVER or leaf.path in _OWN_OPTIONS
                or opt in parser._option_string_actions):
            continue
        if leaf.path.startswith("solver."):
            group = solver
        else:
            if task is None:
                task = parser.add_argument_group(
                    f"task configuration (every other field of the preset; defaults: {where})")
            group = task
        group.add_argument(opt, dest=DEST_PREFIX + leaf.path, default=None, type=_arg_type(leaf),
                           metavar=_metavar(leaf.hint),
                           help=f"(default: {format_leaf(leaf.value)})")
        added.append(opt)
    return added


def config_from_options(base: Any, ns: argparse.Namespace) -> tuple[Any, list[str]]:
    """``base`` (the task's preset) with the generated options given in ``ns``.

    Returns:
        The new preset (every dataclass on the way validated again) and the options given.

    Raises:
        ValueError / TypeError: from the configuration's own checks (the message names the
            field). KeyError: an option of a field ``base`` does not have.
    """
    changes = {dest[len(DEST_PREFIX):]: v for dest, v in vars(ns).items()
               if dest.startswith(DEST_PREFIX) and v is not None}
    if not changes:
        return base, []
    return with_leaves(base, changes), [f"--{k}" for k in changes]
