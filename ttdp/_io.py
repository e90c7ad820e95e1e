"""Atomic file writes (temp file, fsync, ``os.replace``) and versioned, hashed torch files.

A reader (or a crash mid-write) never sees a half-written file: the target either keeps its old
content or holds the complete new one. Imports torch only inside :func:`atomic_save` so that
light callers (the CLI) stay fast.

:func:`save_versioned` / :func:`read_versioned` are the one reader and writer of ttdp's
``torch.save`` files (TTs, solver checkpoints): a dict with ``format`` and ``version`` entries
and a :func:`content_hash` under :data:`HASH_KEY`, checked on every read.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import secrets
from collections.abc import Callable
from typing import IO, Any

__all__ = [
    "save_versioned",
    "read_versioned",
    "check_format",
    "atomic_save",
    "atomic_write_text",
    "atomic_write_bytes",
    "content_hash",
    "verify_hash",
    "first_line",
    "remove_stale_temp_files",
    "HASH_KEY",
    "PathLike",
]

HASH_KEY = "sha256"
"""Entry of a saved dict holding :func:`content_hash` of the other entries."""

PathLike = str | os.PathLike
"""A file path: ``str`` or ``os.PathLike`` (the one alias every ttdp module uses)."""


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


def first_line(exc: BaseException | str) -> str:
    """The first non-empty line of an exception message (torch's loader errors run to pages)."""
    text = str(exc)
    for line in text.splitlines():
        if line.strip():
            return line.strip()
    return type(exc).__name__ if isinstance(exc, BaseException) else ""


def _feed(h: Any, obj: Any, path: set[int]) -> None:
    # Type tags and lengths make the encoding unambiguous: no two different values hash alike
    # by concatenation (e.g. ["ab"] vs ["a", "b"]).
    import torch

    if isinstance(obj, (list, tuple, dict)):
        # A corrupt pickle can make a container hold itself; no file of ours does.
        if id(obj) in path:
            raise ValueError("content_hash: the structure contains itself")
        path.add(id(obj))
        try:
            _feed_container(h, obj, path)
        finally:
            path.discard(id(obj))
    elif obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"T" if obj else b"F")
    elif isinstance(obj, int):
        s = str(obj).encode()
        h.update(b"i%d:" % len(s) + s)
    elif isinstance(obj, float):
        s = repr(obj).encode()  # repr round-trips every float exactly
        h.update(b"f%d:" % len(s) + s)
    elif isinstance(obj, str):
        s = obj.encode("utf-8", "surrogatepass")
        h.update(b"s%d:" % len(s) + s)
    elif isinstance(obj, bytes):
        h.update(b"b%d:" % len(obj) + obj)
    elif isinstance(obj, torch.Tensor):
        t = obj.detach().to("cpu").reshape(-1).contiguous()
        head = f"{t.dtype}:{tuple(obj.shape)}".encode()
        h.update(b"t%d:" % len(head) + head)
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    else:
        raise TypeError(f"content_hash: cannot hash a {type(obj).__name__}")


def _feed_container(h: Any, obj: list | tuple | dict, path: set[int]) -> None:
    if isinstance(obj, dict):
        h.update(b"d%d:" % len(obj))
        for k in sorted(obj, key=repr):
            _feed(h, k, path)
            _feed(h, obj[k], path)
    else:
        h.update(b"l%d:" % len(obj))
        for v in obj:
            _feed(h, v, path)


def verify_hash(state: dict) -> bool:
    """Pop :data:`HASH_KEY` from ``state`` and tell whether it matches the rest.

    Returns True for a dict without the entry (written before hashes existed). Any failure to
    hash (an entry of a type no ttdp file holds, a structure that contains itself) is a
    mismatch.
    """
    if HASH_KEY not in state:
        return True
    stored = state.pop(HASH_KEY)
    try:
        return isinstance(stored, str) and stored == content_hash(state)
    except (TypeError, ValueError, RecursionError):
        return False


def content_hash(obj: Any) -> str:
    """SHA-256 (hex) of a nested structure of dicts, lists, tuples, tensors, str and numbers.

    Tensors count by dtype, shape and bytes; dict entries in key order. The hash of a saved
    dict, stored in it under :data:`HASH_KEY`, lets a loader prove that what it read is what was
    written (a flipped byte that still unpickles would otherwise load as other numbers).
    """
    h = hashlib.sha256()
    _feed(h, obj, set())
    return h.hexdigest()


_TEMP_RE = re.compile(r"^\.(?P<base>.+)\.(?P<pid>\d+)\.[0-9a-f]{8}\.tmp$")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # exists (another user's) or cannot tell: keep its file
    return True


def remove_stale_temp_files(directory: PathLike, bases: tuple[str, ...] | None = None) -> list[str]:
    """Delete temp files that interrupted atomic writes (e.g. ``kill -9``) left in ``directory``.

    Only files named like this module's temp files (``.<base>.<pid>.<hex8>.tmp``) whose writing
    process no longer runs are removed, so a concurrent writer keeps its file.

    Args:
        directory: the directory to clean (nothing happens if it does not exist).
        bases: if given, only temp files of these target names (e.g. ``("run.json",)``).

    Returns:
        Names of the removed files.
    """
    d = os.fspath(directory)
    try:
        names = os.listdir(d)
    except OSError:
        return []
    removed = []
    for name in names:
        m = _TEMP_RE.match(name)
        if m is None or (bases is not None and m["base"] not in bases):
            continue
        if _pid_alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(d, name))
            removed.append(name)
    return sorted(removed)


def check_format(state: object, *, format: str, version: int, kind: str) -> str | None:
    """Why ``state`` is not a dict of this ``format`` and ``version`` (``None`` if it is).

    Args:
        state: what was read.
        format: expected ``state["format"]``, e.g. ``"ttdp.tt"``.
        version: the one ``state["version"]`` this ttdp reads.
        kind: what the format holds, for the message (``"TT"``, ``"solver"``).

    Returns:
        A phrase for an error message, or ``None``.
    """
    if not isinstance(state, dict):
        return f"not a ttdp {kind} file (holds a {type(state).__name__})"
    got = state.get("format")
    if got != format:
        return f"not a ttdp {kind} file (format {got!r}, expected {format!r})"
    ver = state.get("version")
    if isinstance(ver, bool) or not isinstance(ver, int):
        return f"format version must be an int, got {ver!r}"
    if ver != version:
        newer = " (written by a newer ttdp?)" if ver > version else ""
        return f"unsupported format version {ver}{newer}; this ttdp reads {version}"
    return None


def save_versioned(state: dict[str, Any], path: PathLike, *, format: str, version: int) -> None:
    """Write ``{"format": format, "version": version, **state}`` with its hash, atomically.

    Args:
        state: tensors, lists, dicts, str and numbers only (so that the file loads with
            ``torch.load(weights_only=True)``); must not hold ``format``, ``version`` or
            :data:`HASH_KEY`.
        path: target file; its directory must exist.
        format: format name, e.g. ``"ttdp.dp"``. version: format version.
    """
    clash = {"format", "version", HASH_KEY} & set(state)
    if clash:
        raise ValueError(f"argument 'state': reserved entries {sorted(clash)}")
    full = {"format": format, "version": version, **state}
    full[HASH_KEY] = content_hash(full)
    atomic_save(full, path)


def read_versioned(
    path: PathLike,
    *,
    format: str,
    version: int,
    kind: str,
    label: str,
    error: type[Exception],
) -> dict[str, Any]:
    """Read a file written by :func:`save_versioned`, checking it before anything is parsed.

    Args:
        path: the file.
        format, version: what it must hold (see :func:`check_format`).
        kind: what the format holds, for messages (``"TT"``, ``"solver"``).
        label: how messages name the file, e.g. ``"checkpoint"`` -> ``checkpoint 'PATH': ...``.
        error: the exception type raised.

    Returns:
        The dict, without its hash entry.

    Raises:
        error: no such file, a directory, unreadable or corrupt (the stored hash does not
            match), another format or version.
    """
    import torch

    where = f"{label} '{os.fspath(path)}'"
    if not os.path.exists(path):
        raise error(f"{where}: no such file")
    if os.path.isdir(path):
        raise error(f"{where}: is a directory, expected a file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated or foreign files raise many types (RuntimeError, EOFError)
        raise error(
            f"{where}: cannot be read, unreadable or corrupt ({type(e).__name__}: "
            f"{first_line(e)})"
        ) from e
    if isinstance(state, dict) and not verify_hash(state):
        raise error(f"{where}: corrupt: content does not match its stored sha256 hash")
    reason = check_format(state, format=format, version=version, kind=kind)
    if reason is not None:
        raise error(f"{where}: {reason}")
    return state
