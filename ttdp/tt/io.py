"""Saving and loading TTs: one ``torch.save`` file with cores, grid, format version and metadata.

The file holds only tensors, lists, dicts, strings and numbers, so it loads with
``torch.load(weights_only=True)`` (no arbitrary code runs on load). Layout (format version 1)::

    {"format": "ttdp.tt", "version": 1, "shape": [n_1, ...], "ranks": [1, r_1, ..., 1],
     "dtype": "float64", "cores": [tensor (r, n, r'), ...], "grid": Grid.to_dict() | None,
     "metadata": "<JSON text>", "sha256": "<hex>"}

``sha256`` is the content hash of all other entries, written and checked by
:func:`ttdp._io.save_versioned` / :func:`ttdp._io.read_versioned`: :func:`load` rejects a file
whose content differs (a corrupt byte that still unpickles). Files written before
the hash existed have no such entry and still load, unverified.

:func:`to_state` / :func:`from_state` give the same dict (without metadata) for embedding a TT
inside another file, e.g. a solver checkpoint.
"""

from __future__ import annotations

import json
import os
from typing import Any

import torch

from .._io import PathLike, check_format, first_line, read_versioned, save_versioned
from .grid import Grid
from .tensor import TT

__all__ = [
    "save",
    "load",
    "load_metadata",
    "to_state",
    "from_state",
    "TTFileError",
    "FORMAT",
    "VERSION",
]

FORMAT = "ttdp.tt"
VERSION = 1



class TTFileError(ValueError):
    """A TT file (or embedded TT state) is missing, unreadable, corrupt or of another format."""


def to_state(tt: TT) -> dict[str, Any]:
    """A plain dict describing ``tt`` (cores copied to CPU, compact storage).

    Args:
        tt: tensor train.

    Returns:
        Dict of tensors, lists, str and numbers (loadable with ``weights_only=True``).
    """
    if not isinstance(tt, TT):
        raise TypeError(f"argument 'tt': expected a TT, got {type(tt).__name__}")
    # clone() gives each core its own exact-size storage: a view into a larger tensor
    # (e.g. a truncated SVD factor) would otherwise be saved with the whole parent storage.
    cores = [c.detach().to("cpu").clone(memory_format=torch.contiguous_format) for c in tt.cores]
    return {
        "format": FORMAT,
        "version": VERSION,
        "shape": list(tt.shape),
        "ranks": list(tt.ranks),
        "dtype": str(tt.dtype).removeprefix("torch."),
        "cores": cores,
        "grid": tt.grid.to_dict() if tt.grid is not None else None,
    }


def _fail(where: str, msg: str) -> TTFileError:
    return TTFileError(f"{where}: {msg}")


def from_state(
    state: dict[str, Any],
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """Rebuild a TT from :func:`to_state` output, checking format, version and consistency.

    Args:
        state: the dict.
        device: device of the cores (default CPU).
        dtype: floating dtype of the cores (default: as stored).

    Raises:
        TTFileError: wrong format name or version, missing keys, cores inconsistent with the
            recorded shape/ranks or with each other, non-finite cores, or an invalid grid.
    """
    return _from_state(state, "TT state", device, dtype)


def _from_state(
    state: object, where: str, device: torch.device | str | None, dtype: torch.dtype | None
) -> TT:
    if dtype is not None and (not isinstance(dtype, torch.dtype) or not dtype.is_floating_point):
        raise TypeError(f"argument 'dtype': expected a floating torch.dtype, got {dtype!r}")
    if not isinstance(state, dict):
        raise _fail(where, f"expected a dict, got {type(state).__name__}")
    reason = check_format(state, format=FORMAT, version=VERSION, kind="TT")
    if reason is not None:
        raise _fail(where, reason)
    missing = [k for k in ("cores", "shape", "ranks", "grid") if k not in state]
    if missing:
        raise _fail(where, f"missing entries {missing}")
    cores = state["cores"]
    if not isinstance(cores, list) or not cores:
        raise _fail(where, "'cores' must be a non-empty list of tensors")
    for k, c in enumerate(cores):
        if not isinstance(c, torch.Tensor) or c.ndim != 3 or not c.is_floating_point():
            raise _fail(where, f"core {k} is not a 3-D floating tensor")
    if state["shape"] != [c.shape[1] for c in cores]:
        raise _fail(where, f"cores do not match the recorded shape {state['shape']!r}")
    if state["ranks"] != [1] + [c.shape[2] for c in cores]:
        raise _fail(where, f"cores do not match the recorded ranks {state['ranks']!r}")
    if any(not bool(torch.isfinite(c).all()) for c in cores):
        raise _fail(where, "cores contain NaN or inf")
    grid = None
    if state["grid"] is not None:
        try:
            grid = Grid.from_dict(state["grid"])
        except (AttributeError, KeyError, TypeError, ValueError) as e:
            raise _fail(where, f"invalid grid ({e})") from e
    try:
        tt = TT(list(cores), grid)
    except (TypeError, ValueError) as e:
        raise _fail(where, f"inconsistent cores ({e})") from e
    if device is not None or dtype is not None:
        tt = tt.to(device=device, dtype=dtype)
    return tt


def _read(path: PathLike) -> tuple[dict[str, Any], str]:
    state = read_versioned(path, format=FORMAT, version=VERSION, kind="TT", label="TT file",
                           error=TTFileError)
    return state, f"TT file '{os.fspath(path)}'"


def save(tt: TT, path: PathLike, *, metadata: dict[str, Any] | None = None) -> None:
    """Write ``tt`` (cores, grid, format version and optional metadata) atomically to ``path``.

    Args:
        tt: tensor train.
        path: target file (its directory must exist); replaced atomically if present.
        metadata: optional JSON-serializable dict (e.g. solver settings); read back by
            :func:`load_metadata` (JSON round trip: tuples come back as lists).

    Raises:
        TypeError: ``metadata`` is not a dict or not JSON-serializable (nothing is written).
    """
    state = to_state(tt)
    if metadata is not None and not isinstance(metadata, dict):
        raise TypeError(
            f"argument 'metadata': expected a dict or None, got {type(metadata).__name__}"
        )
    try:
        text = json.dumps(metadata if metadata is not None else {}, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise TypeError(f"argument 'metadata': must be JSON-serializable ({e})") from e
    state["metadata"] = text
    del state["format"], state["version"]
    save_versioned(state, path, format=FORMAT, version=VERSION)


def load(
    path: PathLike,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> TT:
    """Read a TT written by :func:`save`.

    Args:
        path: the file.
        device: device of the cores (default CPU).
        dtype: floating dtype of the cores (default: as saved).

    Raises:
        TTFileError: missing, truncated or corrupt file, another format or version, or
            inconsistent content; the message names the path.
    """
    state, where = _read(path)
    try:
        return _from_state(state, where, device, dtype)
    except (TTFileError, TypeError):
        raise
    except Exception as e:  # a corrupt file without a hash can fail anywhere in the checks
        raise _fail(where, f"corrupt content ({type(e).__name__}: {first_line(e)})") from e


def load_metadata(path: PathLike) -> dict[str, Any]:
    """The metadata dict stored by :func:`save` (``{}`` if none was given).

    Raises:
        TTFileError: as :func:`load`, or if the metadata entry is not valid JSON.
    """
    state, where = _read(path)
    # Validates the format and cores too, so a file whose metadata reads fine also loads.
    _from_state(state, where, None, None)
    text = state.get("metadata", "{}")
    try:
        meta = json.loads(text) if isinstance(text, str) else None
    except json.JSONDecodeError as e:
        raise _fail(where, f"metadata is not valid JSON ({e})") from e
    if not isinstance(meta, dict):
        raise _fail(where, "metadata entry is not a JSON object")
    return meta
