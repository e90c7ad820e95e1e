"""Atomic file writes: write a temp file in the target's directory, fsync, then ``os.replace``.

A reader (or a crash mid-write) never sees a half-written file: the target either keeps its old
content or holds the complete new one. Imports torch only inside :func:`atomic_save` so that
light callers (the CLI) stay fast.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable
from typing import IO, Any

__all__ = ["atomic_save", "atomic_write_text", "atomic_write_bytes"]

PathLike = str | os.PathLike


def _fsync_dir(directory: str) -> None:
    # Makes the rename itself durable; not supported everywhere (e.g. Windows), hence best effort.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _atomic_write(path: PathLike, write: Callable[[IO[bytes]], None]) -> None:
    target = os.path.abspath(os.fspath(path))
    directory, base = os.path.split(target)
    if not os.path.isdir(directory):
        raise FileNotFoundError(
            f"cannot write '{os.fspath(path)}': directory '{directory}' does not exist"
        )
    tmp = os.path.join(directory, f".{base}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    # os.open with 0o666 lets the umask decide the permissions, like a plain open() would
    # (tempfile.mkstemp would leave the final file at 0o600).
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(directory)


def atomic_save(obj: Any, path: PathLike) -> None:
    """``torch.save(obj, path)`` atomically.

    Args:
        obj: anything ``torch.save`` accepts (prefer tensors, lists, dicts, str and numbers so
            that the file loads with ``torch.load(weights_only=True)``).
        path: target file; its directory must exist. An existing file is replaced only once the
            new content is complete; on any failure the temp file is removed and the target is
            left untouched.
    """
    import torch

    _atomic_write(path, lambda f: torch.save(obj, f))


def atomic_write_text(text: str, path: PathLike, *, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (same guarantees as :func:`atomic_save`).

    Args:
        text: the full file content.
        path: target file; its directory must exist.
        encoding: text encoding.
    """
    if not isinstance(text, str):
        raise TypeError(f"argument 'text': expected a str, got {type(text).__name__}")
    data = text.encode(encoding)
    _atomic_write(path, lambda f: f.write(data))


def atomic_write_bytes(data: bytes, path: PathLike) -> None:
    """Write ``data`` to ``path`` atomically (same guarantees as :func:`atomic_save`)."""
    if not isinstance(data, (bytes, bytearray)):
        raise TypeError(f"argument 'data': expected bytes, got {type(data).__name__}")
    _atomic_write(path, lambda f: f.write(data))
