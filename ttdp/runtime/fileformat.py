"""The deployable policy file (``.ttdp``): safetensors tensors plus JSON metadata, no pickle.

Layout (the safetensors format, so any safetensors reader opens it): 8 bytes little-endian
header length ``H``, ``H`` bytes of JSON header, then the raw little-endian tensor bytes. The
header maps tensor names to ``{"dtype", "shape", "data_offsets"}``; its ``"__metadata__"`` entry
holds one key, ``"ttdp"``, whose value is the JSON policy description (format name and version,
grids, variable orders, projection, config hash) including a SHA-256 of the tensor bytes, so a
truncated or altered file is refused. Reading parses JSON and copies bytes: nothing in the file
can run code. The reader and writer are implemented here so no extra package is needed.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from dataclasses import dataclass
from typing import Any

import torch

from .._io import atomic_write_bytes

__all__ = ["FORMAT", "VERSION", "PolicyFileError", "PolicyFile", "write_policy_file",
           "read_policy_file"]

FORMAT = "ttdp.policy"
VERSION = 1
_DTYPES = {"F64": torch.float64, "F32": torch.float32}
_CODES = {v: k for k, v in _DTYPES.items()}
_MAX_HEADER = 1 << 26

PathLike = str | os.PathLike


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable, corrupt, foreign or of an unsupported version."""


@dataclass(frozen=True)
class PolicyFile:
    """Contents of a policy file.

    Attributes:
        meta: the JSON policy description (see :func:`ttdp.runtime.export_solution`).
        tensors: name -> CPU tensor (``"core.0"``, ``"core.1"``, ...: the advantage TT's cores
            ``(r_{k-1}, n_k, r_k)`` in TT order).
    """

    meta: dict[str, Any]
    tensors: dict[str, torch.Tensor]


def write_policy_file(
    path: PathLike, meta: dict[str, Any], tensors: dict[str, torch.Tensor]
) -> int:
    """Write a policy file atomically.

    Args:
        path: target file (its directory must exist).
        meta: JSON-serializable description; ``format``, ``version`` and the data hash are added.
        tensors: name -> float64 or float32 tensor (any device; copied to CPU).

    Returns:
        The file size in bytes.
    """
    entries, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        if t.dtype not in _CODES:
            raise TypeError(f"argument 'tensors': '{name}' has dtype {t.dtype}, "
                            "expected float64 or float32")
        arr = t.detach().to("cpu").contiguous().numpy()
        b = arr.astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
        entries[name] = {"dtype": _CODES[t.dtype], "shape": list(t.shape),
                         "data_offsets": [offset, offset + len(b)]}
        blobs.append(b)
        offset += len(b)
    data = b"".join(blobs)
    full = {**meta, "format": FORMAT, "version": VERSION,
            "data_sha256": hashlib.sha256(data).hexdigest()}
    header = {"__metadata__": {"ttdp": json.dumps(full, sort_keys=True)}, **entries}
    hb = json.dumps(header, separators=(",", ":")).encode("utf-8")
    hb += b" " * (-len(hb) % 8)  # safetensors pads the header to 8-byte alignment
    blob = struct.pack("<Q", len(hb)) + hb + data
    atomic_write_bytes(blob, path)
    return len(blob)


def _fail(path: PathLike, why: str) -> PolicyFileError:
    return PolicyFileError(f"'{os.fspath(path)}' is not a valid ttdp policy file: {why}")


def read_policy_file(path: PathLike) -> PolicyFile:
    """Read and verify a policy file.

    Raises:
        PolicyFileError: (one line) missing file, not a safetensors file, no ttdp metadata,
            another format version, or tensor bytes that do not match the recorded hash.
    """
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise PolicyFileError(f"cannot read policy file '{os.fspath(path)}': "
                              f"{e.strerror or e}") from None
    if len(raw) < 8:
        raise _fail(path, "too short")
    (h,) = struct.unpack("<Q", raw[:8])
    if h > min(_MAX_HEADER, len(raw) - 8):
        raise _fail(path, "bad header length (not a safetensors file)")
    try:
        header = json.loads(raw[8 : 8 + h].decode("utf-8"))
        meta = json.loads(header.pop("__metadata__")["ttdp"])
    except (UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError):
        raise _fail(path, "no ttdp metadata (foreign or corrupt file)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _fail(path, f"format is {meta.get('format')!r}, expected {FORMAT!r}"
                    if isinstance(meta, dict) else "metadata is not an object")
    if meta.get("version") != VERSION:
        raise _fail(path, f"format version {meta.get('version')!r}; this ttdp reads version "
                          f"{VERSION}")
    data = raw[8 + h :]
    if hashlib.sha256(data).hexdigest() != meta.get("data_sha256"):
        raise _fail(path, "tensor data does not match its checksum (truncated or altered)")
    tensors = {}
    try:
        for name, e in header.items():
            dt = _DTYPES[e["dtype"]]
            lo, hi = (int(v) for v in e["data_offsets"])
            shape = [int(s) for s in e["shape"]]
            n = 1
            for s in shape:
                n *= s
            if not 0 <= lo <= hi <= len(data) or hi - lo != n * dt.itemsize:
                raise ValueError(name)
            t = torch.frombuffer(bytearray(data[lo:hi]), dtype=dt) if n else torch.empty(0)
            tensors[name] = t.to(dt).reshape(shape)
    except (KeyError, ValueError, TypeError):
        raise _fail(path, "bad tensor table") from None
    return PolicyFile(meta, tensors)
