"""Named-preset lookup shared by the reference systems."""

from __future__ import annotations

from dataclasses import replace
from typing import TypeVar

__all__ = ["resolve_preset"]

P = TypeVar("P")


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
