"""Helpers shared by the reference systems: angle wrapping and named-preset lookup."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TypeVar

import torch

__all__ = ["wrap_angle", "resolve_preset"]

P = TypeVar("P")


def wrap_angle(theta: torch.Tensor) -> torch.Tensor:
    """Angles (any shape) wrapped to ``[-pi, pi)``."""
    return torch.remainder(theta + math.pi, 2 * math.pi) - math.pi


def resolve_preset(preset: str | P, presets: dict[str, P], cls: type, overrides: dict) -> P:
    """A preset given by name (a key of ``presets``) or as an instance of ``cls``, with the
    fields in ``overrides`` replaced.

    Raises:
        ValueError: unknown name. TypeError: neither a name nor a ``cls``.
    """
    if isinstance(preset, str):
        if preset not in presets:
            raise ValueError(
                f"argument 'preset': expected one of {sorted(presets)}, got {preset!r}"
            )
        preset = presets[preset]
    elif not isinstance(preset, cls):
        raise TypeError(
            f"argument 'preset': expected a name or {cls.__name__}, got {preset!r}"
        )
    return replace(preset, **overrides) if overrides else preset
