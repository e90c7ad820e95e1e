"""Shared argument checks for public functions; errors name the argument and the expected form."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import torch

__all__ = [
    "check_tensor",
    "check_finite",
    "check_positive",
    "check_int",
    "check_probability",
    "check_real",
]


_BLOCK_ROWS = 2**14


def _shape_str(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"


def check_tensor(
    name: str,
    x: object,
    shape: Sequence[int | None] | None = None,
    *,
    floating: bool | None = None,
    finite: bool = False,
) -> torch.Tensor:
    """Check that ``x`` is a tensor of the given shape (``None`` = any size on that axis).

    Args:
        name: argument name used in the error message.
        x: the value received.
        shape: expected shape; ``None`` entries match any size.
        floating: ``True`` requires a floating dtype, ``False`` an integer dtype.
        finite: if true, NaN or inf raise ``ValueError``.

    Returns:
        ``x`` unchanged.
    """
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"argument '{name}': expected a torch.Tensor, got {type(x).__name__}")
    if shape is not None:
        ok = x.ndim == len(shape) and all(
            s is None or s == n for s, n in zip(shape, x.shape, strict=False)
        )
        if not ok:
            raise ValueError(
                f"argument '{name}': expected shape {_shape_str(shape)}, got {tuple(x.shape)}"
            )
    if floating is True and not x.is_floating_point():
        raise TypeError(f"argument '{name}': expected a floating tensor, got dtype {x.dtype}")
    if floating is False and (x.is_floating_point() or x.is_complex() or x.dtype == torch.bool):
        raise TypeError(f"argument '{name}': expected an integer tensor, got dtype {x.dtype}")
    if finite:
        check_finite(name, x)
    return x


def check_finite(name: str, x: torch.Tensor, points: torch.Tensor | None = None) -> torch.Tensor:
    """Raise ``ValueError`` if ``x`` holds NaN or inf; name the first bad entry (and its point).

    Args:
        name: what produced ``x`` (argument or function name).
        x: tensor to check.
        points: optional ``(N, d)`` inputs whose row ``i`` produced ``x[i]``; the message then
            names the offending point.
    """
    if not x.is_floating_point() or x.numel() == 0:
        return x
    # Any NaN or inf makes the sum non-finite, so a finite sum proves the tensor finite without
    # torch.isfinite's temporaries (several times the input's size). A non-finite sum (or an
    # overflow of large finite values) falls back to the exact check, in row blocks.
    if bool(torch.isfinite(x.sum())):
        return x
    rows = x.reshape(1) if x.ndim == 0 else x
    for s in range(0, rows.shape[0], _BLOCK_ROWS):
        bad = ~torch.isfinite(rows[s : s + _BLOCK_ROWS])
        if bool(bad.any()):
            first = bad.nonzero()[0].tolist()
            where = () if x.ndim == 0 else (s + first[0], *first[1:])
            val = x[where].item()
            msg = f"'{name}' contains a non-finite value {val} at index {where}"
            if points is not None and where:
                p = points[where[0]].tolist()
                msg += f" (input point {p})"
            raise ValueError(msg)
    return x


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Check a real scalar is positive (or non-negative) and finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"argument '{name}': expected a real number, got {value!r}") from None
    if v != v or v in (float("inf"), float("-inf")) or v < 0 or (v == 0 and not allow_zero):
        form = "a finite number >= 0" if allow_zero else "a finite number > 0"
        raise ValueError(f"argument '{name}': expected {form}, got {value!r}")
    return v


def check_int(name: str, value: int, *, minimum: int | None = None) -> int:
    """Check an integer argument (bools rejected) with an optional lower bound."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"argument '{name}': expected an int, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"argument '{name}': expected an int >= {minimum}, got {value}")
    return value


def check_probability(name: str, value: float) -> float:
    """Check a real scalar in [0, 1]."""
    v = check_positive(name, value, allow_zero=True)
    if v > 1:
        raise ValueError(f"argument '{name}': expected a number in [0, 1], got {value!r}")
    return v


def check_real(name: str, value: object) -> float:
    """A finite real scalar (number or one-element tensor) as a float; bools are refused."""
    if isinstance(value, torch.Tensor):
        if value.numel() != 1:
            raise ValueError(
                f"argument '{name}': expected a scalar, got shape {tuple(value.shape)}"
            )
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"argument '{name}': expected a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"argument '{name}': expected a finite number, got {value!r}")
    return v
