"""SolverConfig: the frozen settings of the TT value-iteration solver, composed of the settings of
its parts: the value cross, the advantage cross (:class:`ttdp.tt.CrossConfig`), their warm start
(:class:`ttdp.tt.warm.WarmConfig`) and the argmax (:class:`ttdp.optim.TTGOConfig`).

``to_dict`` nests the parts (``{"value": {"eps": ...}, ...}``); ``from_dict`` also reads the flat
layout of files written before the parts were composed (``eps_v``, ``max_rank_a``, ...).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import torch

from .._validate import check_int, check_positive, check_probability
from ..optim import TTGOConfig
from ..tt.cross import CrossConfig
from ..tt.warm import WarmConfig
from .problem import RewardScaling

__all__ = ["SolverConfig", "ConfigMismatch", "RESUME_FREE_FIELDS", "LEGACY_FIELDS", "flatten"]

# Fields a resumed run may change: they only decide when to stop or where to compute.
RESUME_FREE_FIELDS = frozenset({"max_iterations", "delta_max", "device", "max_batch"})

_DTYPES = {"float32": torch.float32, "float64": torch.float64}

LEGACY_FIELDS: dict[str, tuple[str, ...]] = {
    "eps_v": ("value", "eps"), "max_rank_v": ("value", "max_rank"),
    "max_sweeps_v": ("value", "max_sweeps"), "eps_a": ("advantage", "eps"),
    "max_rank_a": ("advantage", "max_rank"), "max_sweeps_a": ("advantage", "max_sweeps"),
    "warm_start": ("warm", "enabled"), "warm_rank_fraction": ("warm", "rank_fraction"),
    "retry_factor": ("warm", "retry_factor"),
}
"""Flat fields of configurations written before composition -> their place now (``kick_rank``
and ``slice_factor`` set both crosses' fields; a ``kick_rank`` of ``None`` meant the cross
default)."""
# The solver sets these fields of every cross from its own (one seed stream, one dtype/device).
_CROSS_RUN_FIELDS = ("seed", "max_batch", "dtype", "device")
_PARTS = {"value": CrossConfig, "advantage": CrossConfig, "ttgo": TTGOConfig, "warm": WarmConfig}


def _cross(**kw: Any) -> Any:
    return field(default_factory=lambda: CrossConfig(**kw))


class ConfigMismatch(ValueError):
    """A checkpoint or solution was made with another problem or configuration."""


@dataclass(frozen=True)
class SolverConfig:
    """Settings of :func:`ttdp.dp.solve` (Algorithm 1 of the paper).

    Attributes:
        value: the value crosses (``eps``: relative accuracy, also of rounding; ``max_rank``;
            ``max_sweeps``; ...). Their ``seed``, ``max_batch``, ``dtype`` and ``device`` are
            set by the solver from the fields below.
        advantage: the advantage cross (as ``value``).
        ttgo: :class:`ttdp.optim.TTGOConfig` for ``argmax_a A(s, a)`` (``None``: its defaults).
        warm: how each cross starts from the previous iterate (:class:`ttdp.tt.warm.WarmConfig`).
        n_v: value updates (policy-evaluation steps) per iteration.
        alpha: advantage blending ``A^k = alpha A_hat + (1 - alpha) A^{k-1}``, in ``(0, 1]``.
        delta_max: stop when ``||V^k - V^{k-1}|| / ||V^{k-1}|| <= delta_max``.
        max_iterations: most policy-iteration steps.
        max_batch: most points per function call and per TT evaluation (memory bound).
        dtype: float dtype of the TTs (``torch.float64`` or ``torch.float32``).
        device: device of the TTs and of the evaluations (``None``: CPU).
        seed: seed of all crosses and TTGO calls (a run is reproducible from it).
        reward_scaling: ``"none"`` (reward as is) or ``"dt"`` (reward times ``dt``, as in the
            authors' code).
        cache_policy: remember ``pi^k(s)`` per grid state within an iteration, so the ``n_v``
            value updates never recompute the argmax at a state already seen.
        lookahead: candidates per state for ``pi^k`` (1: TTGO's argmax of ``A^{k-1}``). With
            ``c > 1`` TTGO proposes its ``c`` best actions (one per beam, the argmax first) and
            the one with the largest one-step backup ``R + gamma V^{k-1}(f(s, a))`` is taken,
            so an error of ``A`` near the gaps between good actions does not reach the value
            target (``c`` times the model evaluations of the policy).
        value_smoothing: names of continuous state axes along which ``V`` is smoothed after
            each value cross that changed it (:func:`ttdp.tt.smooth.smooth`, the three-point
            binomial filter; ranks unchanged). On fine axes a cross's error alternates from
            node to node; looked up at next states a few nodes away, it does not cancel in the
            advantage target ``R + gamma V(f(s, a)) - V(s)`` and the advantage cross then
            spends rank on it (see ``docs/solver.md``). A name given twice is filtered twice
            (the five-point binomial filter). Empty: no smoothing.
        stop_on_inaccurate: a factor ``c >= 1``: stop as soon as an iteration's value or
            advantage cross ends with a validation error above ``c`` x its eps (a rank cap or
            sweep limit reached before the tolerance) and return the iterate before it, with
            stop reason ``inaccurate``. The iterates built on such a cross drift: on the
            ``paper`` pushing preset one advantage cross at 3.1 x eps took the policy from
            100 % to 52 % success. ``None``: warn (above 10 x eps) and go on.
    """

    value: CrossConfig = _cross(eps=1e-3, max_rank=64, max_sweeps=10)
    advantage: CrossConfig = _cross(eps=1e-3, max_rank=64, max_sweeps=10)
    ttgo: TTGOConfig = field(default_factory=TTGOConfig)
    warm: WarmConfig = field(default_factory=WarmConfig)
    n_v: int = 1
    alpha: float = 1.0
    delta_max: float = 1e-4
    max_iterations: int = 100
    max_batch: int = 2**16
    dtype: torch.dtype = torch.float64
    device: str | None = None
    seed: int = 0
    reward_scaling: RewardScaling = RewardScaling.NONE
    cache_policy: bool = True
    lookahead: int = 1
    value_smoothing: tuple[str, ...] = ()
    stop_on_inaccurate: float | None = None

    def __post_init__(self) -> None:
        for name, cls in _PARTS.items():
            part = getattr(self, name)
            if part is None and name == "ttgo":
                object.__setattr__(self, "ttgo", TTGOConfig())
            elif isinstance(part, dict):  # e.g. SolverConfig(value={"eps": 1e-4})
                object.__setattr__(self, name, _part(name, part))
            elif not isinstance(part, cls):
                raise TypeError(f"argument '{name}': expected a {cls.__name__}, got "
                                f"{type(part).__name__}")
        check_int("n_v", self.n_v, minimum=1)
        check_int("lookahead", self.lookahead, minimum=1)
        names = self.value_smoothing
        if isinstance(names, str) or not isinstance(names, (tuple, list)) or not all(
                isinstance(x, str) and x for x in names):
            raise ValueError("argument 'value_smoothing': expected a tuple of state axis names, "
                             f"got {names!r}")
        object.__setattr__(self, "value_smoothing", tuple(names))
        check_probability("alpha", self.alpha)
        if self.alpha == 0:
            raise ValueError("argument 'alpha': expected a number in (0, 1], got 0")
        check_positive("delta_max", self.delta_max, allow_zero=True)
        check_int("max_iterations", self.max_iterations, minimum=0)
        check_int("max_batch", self.max_batch, minimum=1)
        if isinstance(self.dtype, str):
            if self.dtype not in _DTYPES:
                raise ValueError(
                    f"argument 'dtype': expected one of {sorted(_DTYPES)}, got {self.dtype!r}"
                )
            object.__setattr__(self, "dtype", _DTYPES[self.dtype])
        if self.dtype not in (torch.float32, torch.float64):
            raise ValueError(
                f"argument 'dtype': expected torch.float32 or float64, got {self.dtype}"
            )
        if self.device is not None:
            object.__setattr__(self, "device", str(torch.device(self.device)))
        check_int("seed", self.seed, minimum=0)
        try:
            object.__setattr__(self, "reward_scaling", RewardScaling(self.reward_scaling))
        except ValueError:
            raise ValueError(
                f"argument 'reward_scaling': expected 'none' or 'dt', got {self.reward_scaling!r}"
            ) from None
        if not isinstance(self.cache_policy, bool):
            raise TypeError(f"argument 'cache_policy': expected a bool, got {self.cache_policy!r}")
        c = self.stop_on_inaccurate
        if c is not None and (isinstance(c, bool) or not isinstance(c, (int, float))
                              or not math.isfinite(c) or c < 1):
            raise ValueError("argument 'stop_on_inaccurate': expected None or a number >= 1, "
                             f"got {c!r}")

    def cross_config(self, part: str, seed: int) -> CrossConfig:
        """The settings of one cross of ``part`` (``"value"`` or ``"advantage"``) with this run's
        ``seed`` (of that cross), ``max_batch``, ``dtype`` and ``device``."""
        return dataclasses.replace(getattr(self, part), seed=seed, max_batch=self.max_batch,
                                   dtype=self.dtype, device=self.device)

    def replace(self, **changes: Any) -> SolverConfig:
        """A copy with some fields changed (validated again). A part may be given as a dict of
        its fields to change, e.g. ``replace(value={"max_rank": 128})``."""
        for name in _PARTS:
            if isinstance(changes.get(name), dict):
                changes[name] = dataclasses.replace(getattr(self, name), **changes[name])
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict: the parts nested, dtype as a string."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in _PARTS:
                v = _jsonable(dataclasses.asdict(v))
            elif f.name == "dtype":
                v = str(v).replace("torch.", "")
            elif f.name == "reward_scaling":
                v = v.value
            elif isinstance(v, float) and not math.isfinite(v):
                v = repr(v)
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SolverConfig:
        """Inverse of :meth:`to_dict` (missing fields take their defaults); also reads the flat
        layout of older files (:data:`LEGACY_FIELDS`, ``kick_rank``).

        Raises:
            ValueError: an entry that is no field (the message names it).
        """
        d = dict(d)
        parts: dict[str, dict[str, Any]] = {}
        for name in _PARTS:
            part = d.pop(name, None)
            if isinstance(part, dict):
                parts[name] = dict(part)
        for old, (part, key) in LEGACY_FIELDS.items():
            if old in d:
                parts.setdefault(part, {})[key] = d.pop(old)
        kick = d.pop("kick_rank", None)
        if kick is not None:
            for part in ("value", "advantage"):
                parts.setdefault(part, {})["kick_rank"] = kick
        if "slice_factor" in d:  # a solver field for a while; None is a value here
            sf = d.pop("slice_factor")
            for part in ("value", "advantage"):
                parts.setdefault(part, {})["slice_factor"] = sf
        unknown = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"solver configuration: unknown entries {unknown}")
        return cls(**{k: _part(k, v) for k, v in parts.items()}, **d)

    def check_resumable(self, other: dict[str, Any], what: str = "checkpoint") -> None:
        """Raise :class:`ConfigMismatch` if ``other`` (a :meth:`to_dict`, in either layout)
        differs in a field that changes the iterates (anything but ``RESUME_FREE_FIELDS``)."""
        mine = flatten(self.to_dict())
        # A field the stored config lacks (written before the field existed) had its default.
        theirs = flatten(SolverConfig.from_dict(other).to_dict())
        diff = sorted(k for k in set(mine) | set(theirs)
                      if k not in RESUME_FREE_FIELDS and not _set_by_solver(k)
                      and mine.get(k) != theirs.get(k))
        if diff:
            parts = ", ".join(f"{k}: {theirs.get(k)!r} vs {mine.get(k)!r}" for k in diff)
            raise ConfigMismatch(
                f"the {what} was made with another solver configuration ({what} vs now: {parts})"
            )


def _set_by_solver(key: str) -> bool:
    """``value.seed`` and the like: fields of a cross that the solver overwrites."""
    part, _, name = key.partition(".")
    return part in ("value", "advantage") and name in _CROSS_RUN_FIELDS


def _default_part(name: str) -> Any:
    return SolverConfig.__dataclass_fields__[name].default_factory()


def _part(name: str, d: dict[str, Any], base: Any = None) -> Any:
    """A part (``value``/``advantage``/``ttgo``/``warm``) from a dict of its fields, on top of
    ``base`` (default: the solver's default of that part)."""
    names = {f.name for f in dataclasses.fields(_PARTS[name])}
    unknown = sorted(set(d) - names)
    if unknown and name != "ttgo":  # stored TTGO settings have always been read leniently
        raise ValueError(
            f"solver configuration: unknown entries {[f'{name}.{k}' for k in unknown]}"
        )
    d = {k: v for k, v in d.items() if k in names}
    if isinstance(d.get("dtype"), str):
        d["dtype"] = _DTYPES.get(d["dtype"], d["dtype"])
    return dataclasses.replace(_default_part(name) if base is None else base, **d)


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"value": {"eps": 1e-3}} -> {"value.eps": 1e-3}`` (nested dicts only)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, torch.dtype):
        return str(x).replace("torch.", "")
    if hasattr(x, "value") and isinstance(x.value, (str, int)):
        return x.value
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    return repr(x)
