"""Frozen configuration dataclasses as JSON and as ``PATH = value`` leaves, led by type hints.

A task's preset (grids, model parameters, discount, solver configuration, evaluation settings)
is a tree of frozen dataclasses. :func:`to_json` writes it as plain JSON data and
:func:`from_json` rebuilds it from the field annotations alone, so a run directory reloads its
own configuration whatever the presets in code say later. :func:`leaves` lists the settable
scalar fields of such a tree (``solver.value.eps``, ``params.mu_p``) and :func:`with_leaves`
replaces some of them; the command line is generated from these two.

Rules (no per-class code): a dataclass that defines both ``to_dict`` and ``from_dict`` (the grids,
the solver configuration) is stored through them; any other dataclass as an object of its
``init`` fields (derived ``init=False`` fields are left out, and ignored when read); enums by
value; tuples as lists; ``torch.dtype`` as its name. A field missing from the data takes its
default (fields added after the file was written).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import types
import typing
from collections.abc import Iterator
from typing import Any

import torch

__all__ = ["ConfigJSONError", "to_json", "from_json", "leaves", "with_leaves", "Leaf",
           "parse_leaf", "format_leaf"]

_DTYPES = {"float32": torch.float32, "float64": torch.float64, "float16": torch.float16,
           "bfloat16": torch.bfloat16}
_SCALARS = (bool, int, float, str)


class ConfigJSONError(ValueError):
    """A configuration that cannot be written to or read from JSON; the message names the
    entry (e.g. ``config.params.mu_p``)."""


def _own_codec(cls: type) -> bool:
    return callable(getattr(cls, "to_dict", None)) and callable(getattr(cls, "from_dict", None))


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception as e:  # NameError, TypeError: annotations that do not resolve
        raise ConfigJSONError(f"the field annotations of {cls.__qualname__} do not resolve "
                              f"({e})") from None


def _init_fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init]


def to_json(obj: Any, where: str = "config") -> Any:
    """``obj`` as JSON data (dicts, lists, str, numbers, bool, None).

    Raises:
        ConfigJSONError: a value of a kind the rules above do not cover (named by ``where``).
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if _own_codec(type(obj)):
            return obj.to_dict()
        return {f.name: to_json(getattr(obj, f.name), f"{where}.{f.name}")
                for f in _init_fields(type(obj))}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, torch.dtype):
        return str(obj).replace("torch.", "")
    if obj is None or isinstance(obj, _SCALARS):
        return obj
    if isinstance(obj, (tuple, list)):
        return [to_json(v, f"{where}[{k}]") for k, v in enumerate(obj)]
    if isinstance(obj, dict) and all(isinstance(k, str) for k in obj):
        return {k: to_json(v, f"{where}.{k}") for k, v in obj.items()}
    raise ConfigJSONError(f"'{where}': cannot store a {type(obj).__name__} in a run file")


def _union_args(tp: Any) -> tuple | None:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return typing.get_args(tp)
    return None


def from_json(tp: Any, data: Any, where: str = "config") -> Any:
    """The value of type ``tp`` (a class or a type hint) that :func:`to_json` wrote as ``data``.

    Raises:
        ConfigJSONError: ``data`` does not have the form of ``tp``, an entry is unknown, or a
            field without default is missing (named by ``where``); the dataclasses' own checks
            (``ValueError``/``TypeError``) come out as this error too.
    """
    if tp is Any or tp is object:
        return data
    args = _union_args(tp)
    if args is not None:
        if data is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return from_json(a, data, where)
            except ConfigJSONError as e:
                errors.append(str(e))
        raise ConfigJSONError(errors[0] if len(errors) == 1 else
                              f"'{where}': {data!r} fits none of {tp}")
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        if data not in typing.get_args(tp):
            raise ConfigJSONError(f"'{where}': expected one of {list(typing.get_args(tp))}, "
                                  f"got {data!r}")
        return data
    if origin is tuple:
        if not isinstance(data, list):
            raise ConfigJSONError(f"'{where}': expected a list, got {data!r}")
        targs = typing.get_args(tp)
        if len(targs) == 2 and targs[1] is Ellipsis:
            targs = (targs[0],) * len(data)
        elif targs and len(targs) != len(data):
            raise ConfigJSONError(f"'{where}': expected {len(targs)} entries, got {data!r}")
        if not targs:
            targs = (Any,) * len(data)
        return tuple(from_json(t, v, f"{where}[{k}]")
                     for k, (t, v) in enumerate(zip(targs, data, strict=True)))
    if origin in (list, dict) or tp in (list, dict):
        if not isinstance(data, origin or tp):
            raise ConfigJSONError(f"'{where}': expected a {(origin or tp).__name__}, got "
                                  f"{data!r}")
        return data
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _dataclass_from_json(tp, data, where)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(data)
        except ValueError:
            raise ConfigJSONError(f"'{where}': expected one of "
                                  f"{[m.value for m in tp]}, got {data!r}") from None
    if tp is torch.dtype:
        if data not in _DTYPES:
            raise ConfigJSONError(f"'{where}': expected one of {sorted(_DTYPES)}, got {data!r}")
        return _DTYPES[data]
    if tp is bool:
        if not isinstance(data, bool):
            raise ConfigJSONError(f"'{where}': expected true or false, got {data!r}")
        return data
    if tp is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ConfigJSONError(f"'{where}': expected an integer, got {data!r}")
        return data
    if tp is float:
        if isinstance(data, bool) or not isinstance(data, (int, float)):
            raise ConfigJSONError(f"'{where}': expected a number, got {data!r}")
        return float(data)
    if tp is str:
        if not isinstance(data, str):
            raise ConfigJSONError(f"'{where}': expected a string, got {data!r}")
        return data
    raise ConfigJSONError(f"'{where}': cannot read a value of type {tp} from a run file")


def _dataclass_from_json(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigJSONError(f"'{where}': expected an object of the fields of "
                              f"{cls.__name__}, got {data!r}")
    try:
        if _own_codec(cls):
            return cls.from_dict(data)
        hints = _hints(cls)
        fields = _init_fields(cls)
        derived = {f.name for f in dataclasses.fields(cls) if not f.init}
        unknown = sorted(set(data) - {f.name for f in fields} - derived)
        if unknown:
            raise ConfigJSONError(f"'{where}': unknown entries {unknown} for {cls.__name__}")
        kw = {}
        for f in fields:
            if f.name in data:
                kw[f.name] = from_json(hints.get(f.name, Any), data[f.name], f"{where}.{f.name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigJSONError(f"'{where}': missing entry {f.name!r} of {cls.__name__}")
        return cls(**kw)
    except ConfigJSONError:
        raise
    except (ValueError, TypeError, KeyError) as e:
        msg = str(e).splitlines()[0] if str(e).strip() else type(e).__name__
        raise ConfigJSONError(f"'{where}': {msg}") from None


# ---- leaves: the settable scalar fields of a configuration tree ------------------------------
@dataclasses.dataclass(frozen=True)
class Leaf:
    """One settable field of a configuration tree.

    Attributes:
        path: dotted field path from the root, e.g. ``"solver.value.eps"``.
        hint: the field's type hint. value: its value in the tree.
    """

    path: str
    hint: Any
    value: Any


def _is_scalar_hint(tp: Any) -> bool:
    args = _union_args(tp)
    if args is not None:
        return all(a is type(None) or _is_scalar_hint(a) for a in args)
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        return True
    if origin is tuple:
        targs = [a for a in typing.get_args(tp) if a is not Ellipsis]
        return bool(targs) and all(a in (int, float, bool, str) for a in targs)
    return tp in _SCALARS or tp is torch.dtype or (isinstance(tp, type)
                                                  and issubclass(tp, enum.Enum))


def leaves(obj: Any, prefix: str = "") -> Iterator[Leaf]:
    """Every scalar field of the dataclass tree ``obj`` (depth first, declaration order):
    numbers, bools, strings, enums, dtypes, optionals and tuples of these. Fields of other kinds
    (a grid's list of axes) are not leaves; ``name`` and ``description`` strings are labels,
    not settings, and are left out."""
    hints = _hints(type(obj))
    for f in _init_fields(type(obj)):
        v = getattr(obj, f.name)
        path = prefix + f.name
        hint = hints.get(f.name, Any)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            yield from leaves(v, path + ".")
        elif _is_scalar_hint(hint) and not (f.name in ("name", "description")
                                            and isinstance(v, str)):
            yield Leaf(path, hint, v)


def with_leaves(obj: Any, changes: dict[str, Any]) -> Any:
    """``obj`` with the leaves at the dotted paths of ``changes`` replaced (each dataclass on
    the way rebuilt by ``dataclasses.replace``, so its own checks run).

    Raises:
        KeyError: a path that is no field. ValueError / TypeError: from the dataclasses' checks.
    """
    groups: dict[str, dict[str, Any]] = {}
    direct: dict[str, Any] = {}
    for path, v in changes.items():
        head, _, rest = path.partition(".")
        if not any(f.name == head for f in _init_fields(type(obj))):
            raise KeyError(f"{type(obj).__name__} has no field {head!r}")
        if rest:
            groups.setdefault(head, {})[rest] = v
        else:
            direct[head] = v
    for head, sub in groups.items():
        direct[head] = with_leaves(getattr(obj, head), sub)
    return dataclasses.replace(obj, **direct) if direct else obj


def format_leaf(value: Any) -> str:
    """A leaf's value as the command line writes it (``0.001``, ``none``, ``-0.5,0.5``)."""
    if value is None:
        return "none"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, torch.dtype):
        return str(value).replace("torch.", "")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return ",".join(format_leaf(v) for v in value)
    return repr(value) if isinstance(value, float) else str(value)


def parse_leaf(hint: Any, text: str) -> Any:
    """Read a command-line value of a leaf of type ``hint``.

    Raises:
        ValueError: the text is not a value of that type (the message says what is expected).
    """
    t = text.strip()
    args = _union_args(hint)
    if args is not None:
        if t.lower() == "none" and type(None) in args:
            return None
        wanted = []
        for a in args:
            if a is type(None):
                continue
            try:
                return parse_leaf(a, t)
            except ValueError as e:
                wanted.append(str(e))
        raise ValueError(" or ".join(wanted) + (" or none" if type(None) in args else ""))
    origin = typing.get_origin(hint)
    if origin is typing.Literal:
        choices = typing.get_args(hint)
        for c in choices:
            if t == str(c):
                return c
        raise ValueError(f"expected one of {list(choices)}, got {text!r}")
    if origin is tuple:
        targs = typing.get_args(hint)
        parts = [p for p in t.split(",")] if t else []
        if len(targs) == 2 and targs[1] is Ellipsis:
            targs = (targs[0],) * len(parts)
        if len(parts) != len(targs):
            raise ValueError(f"expected {len(targs)} comma-separated values, got {text!r}")
        return tuple(parse_leaf(a, p) for a, p in zip(targs, parts, strict=True))
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(t)
        except ValueError:
            raise ValueError(f"expected one of {[m.value for m in hint]}, got {text!r}") from None
    if hint is torch.dtype:
        if t not in ("float32", "float64"):
            raise ValueError(f"expected float32 or float64, got {text!r}")
        return _DTYPES[t]
    if hint is bool:
        low = t.lower()
        if low in ("true", "1", "yes"):
            return True
        if low in ("false", "0", "no"):
            return False
        raise ValueError(f"expected true or false, got {text!r}")
    if hint is int:
        try:
            return int(t)
        except ValueError:
            raise ValueError(f"expected an integer, got {text!r}") from None
    if hint is float:
        try:
            v = float(t)
        except ValueError:
            v = math.nan
        if math.isnan(v):
            raise ValueError(f"expected a number, got {text!r}")
        return v
    if hint is str:
        return t
    raise ValueError(f"cannot read a value of type {hint} from {text!r}")
