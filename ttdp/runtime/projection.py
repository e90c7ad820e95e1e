"""The state projection stored in a policy file: per natural state axis, clamp, wrap or keep.

A policy looks its states up after the problem's ``project`` step (e.g. the pusher's clamps of
the block and pusher coordinates and the wrap of the angle). The file cannot hold code, so the
projection is stored as data: a list with one entry per state axis in natural order,

- ``{"op": "none"}``: keep the value;
- ``{"op": "clamp", "lo": a, "hi": b}``: ``min(max(x, a), b)`` (``torch.clamp``);
- ``{"op": "wrap", "lo": a, "period": p}``: values outside ``[a, a + p)`` become
  ``a + ((x - a) mod p)``; values inside are kept bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

__all__ = [
    "Projection", "check_projection", "projection_to_json", "project_batch", "project_values",
    "project_array",
]

Projection = tuple[tuple[str, float, float], ...]
"""Normalized projection: per axis ``(op, a, b)`` with ``b`` the upper end or the period."""


def check_projection(spec: Any, n: int) -> Projection:
    """Validate a projection spec (list of ``n`` dicts, see the module doc) or ``None``.

    Returns:
        The normalized :data:`Projection` (``None`` -> all ``"none"``).

    Raises:
        ValueError: wrong length, unknown op, non-finite or inverted bounds.
    """
    if spec is None:
        return tuple(("none", 0.0, 0.0) for _ in range(n))
    if not isinstance(spec, (list, tuple)) or len(spec) != n:
        raise ValueError(f"argument 'projection': expected a list of {n} axis entries, "
                         f"got {spec!r}")
    out = []
    for k, e in enumerate(spec):
        op = e.get("op") if isinstance(e, dict) else None
        try:
            if op == "none":
                out.append(("none", 0.0, 0.0))
                continue
            if op == "clamp":
                a, b = float(e["lo"]), float(e["hi"])
                ok = a <= b
            elif op == "wrap":
                a, b = float(e["lo"]), float(e["period"])
                ok = b > 0
            else:
                raise KeyError("op")
        except (KeyError, TypeError, ValueError):
            raise ValueError(
                f"argument 'projection': entry {k} must be {{'op': 'none'}}, {{'op': 'clamp', "
                f"'lo', 'hi'}} or {{'op': 'wrap', 'lo', 'period'}}, got {e!r}"
            ) from None
        if not (ok and math.isfinite(a) and math.isfinite(b)):
            raise ValueError(f"argument 'projection': entry {k} has bad bounds {e!r}")
        out.append((op, a, b))
    return tuple(out)


def projection_to_json(proj: Projection) -> list[dict[str, Any]]:
    """The JSON form of a normalized projection."""
    out: list[dict[str, Any]] = []
    for op, a, b in proj:
        if op == "clamp":
            out.append({"op": op, "lo": a, "hi": b})
        elif op == "wrap":
            out.append({"op": op, "lo": a, "period": b})
        else:
            out.append({"op": "none"})
    return out


def _wrap_t(x: torch.Tensor, lo: float, period: float) -> torch.Tensor:
    w = torch.remainder(x - lo, period) + lo
    # remainder can round up to exactly lo + period for tiny negative arguments
    w = torch.where(w >= lo + period, w - period, w)
    inside = (x >= lo) & (x < lo + period)
    return torch.where(inside, x, w)


def project_batch(proj: Projection, x: torch.Tensor) -> torch.Tensor:
    """Apply the projection to ``x``: ``(N, n)`` float, natural order -> ``(N, n)`` (new tensor
    when any axis changes; ``x`` itself when every op is ``"none"``)."""
    if all(op == "none" for op, _, _ in proj):
        return x
    cols = []
    for k, (op, a, b) in enumerate(proj):
        c = x[:, k]
        if op == "clamp":
            c = c.clamp(a, b)
        elif op == "wrap":
            c = _wrap_t(c, a, b)
        cols.append(c)
    return torch.stack(cols, dim=1)


def project_values(proj: Projection, x: list[float]) -> list[float]:
    """Apply the projection to one state given as ``n`` Python floats (natural order)."""
    out = list(x)
    for k, (op, a, b) in enumerate(proj):
        v = out[k]
        if op == "clamp":
            out[k] = a if v < a else (b if v > b else v)
        elif op == "wrap" and not a <= v < a + b:
            w = (v - a) % b + a
            out[k] = w - b if w >= a + b else w
    return out


def project_array(proj: Projection, x: np.ndarray, order: list[int]) -> np.ndarray:
    """The projection on a NumPy batch, columns returned in ``order``: ``(N, n)`` natural order
    -> ``(N, n)`` new array whose column ``j`` is projected column ``order[j]``. Same values
    as :func:`project_batch` (the wrap goes through :func:`torch.remainder` on the out-of-range
    entries only, so the two agree bit for bit)."""
    out = x[:, order]
    for j, k in enumerate(order):
        op, a, b = proj[k]
        if op == "clamp":
            col = out[:, j]
            np.maximum(col, a, out=col)
            np.minimum(col, b, out=col)
        elif op == "wrap":
            col = out[:, j]
            bad = ~((col >= a) & (col < a + b))
            if bad.any():
                w = _wrap_t(torch.from_numpy(col[bad]), a, b).numpy()
                col[bad] = w
    return out
