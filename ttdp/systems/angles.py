"""Angle wrapping, the one definition every system and simulator uses."""

from __future__ import annotations

import math

import torch

__all__ = ["wrap_angle"]


def wrap_angle(theta: torch.Tensor) -> torch.Tensor:
    """``((theta + pi) mod 2 pi) - pi`` in ``[-pi, pi)`` (any shape, float).

    Angles already in ``[-pi, pi)`` are returned unchanged (bit for bit), so wrapping is
    idempotent and adds no round-off to steps that do not cross the cut.
    """
    w = torch.remainder(theta + math.pi, 2.0 * math.pi) - math.pi
    # remainder can round up to exactly 2 pi for tiny negative arguments
    w = torch.where(w >= math.pi, w - 2.0 * math.pi, w)
    inside = (theta >= -math.pi) & (theta < math.pi)
    return torch.where(inside, theta, w)
