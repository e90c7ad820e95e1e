"""SolverConfig: the frozen settings of the TT value-iteration solver, with named presets."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import torch

from .._validate import check_int, check_positive, check_probability
from ..optim import TTGOConfig
from .problem import RewardScaling

__all__ = ["SolverConfig", "SOLVER_PRESETS", "ConfigMismatch", "RESUME_FREE_FIELDS"]

# Fields a resumed run may change: they only decide when to stop or where to compute.
RESUME_FREE_FIELDS = frozenset({"max_iterations", "delta_max", "device", "max_batch"})

_DTYPES = {"float32": torch.float32, "float64": torch.float64}


class ConfigMismatch(ValueError):
    """A checkpoint or solution was made with another problem or configuration."""


@dataclass(frozen=True)
class SolverConfig:
    """Settings of :func:`ttdp.dp.solve` (Algorithm 1 of the paper).

    Attributes:
        eps_v: relative accuracy of TT-Cross (and rounding) for the value function.
        eps_a: relative accuracy of TT-Cross (and rounding) for the advantage function.
        max_rank_v: rank cap of the value TT.
        max_rank_a: rank cap of the advantage TT.
        max_sweeps_v: most cross sweeps per value update.
        max_sweeps_a: most cross sweeps per advantage fit.
        n_v: value updates (policy-evaluation steps) per iteration.
        alpha: advantage blending ``A^k = alpha A_hat + (1 - alpha) A^{k-1}``, in ``(0, 1]``.
        delta_max: stop when ``||V^k - V^{k-1}|| / ||V^{k-1}|| <= delta_max``.
        max_iterations: most policy-iteration steps.
        ttgo: :class:`ttdp.optim.TTGOConfig` for ``argmax_a A(s, a)`` (``None``: its defaults).
        max_batch: most points per function call and per TT evaluation (memory bound).
        dtype: float dtype of the TTs (``torch.float64`` or ``torch.float32``).
        device: device of the TTs and of the evaluations (``None``: CPU).
        seed: seed of all crosses and TTGO calls (a run is reproducible from it).
        reward_scaling: ``"none"`` (reward as is) or ``"dt"`` (reward times ``dt``, as in the
            authors' code).
        warm_start: start each value cross from the previous value TT and each advantage
            cross from the previous advantage TT.
        warm_rank_fraction: a warm start is truncated to at most this fraction of the rank cap
            (cross only adds pivots, so a start at the cap could not adapt), in ``(0, 1]``.
        retry_factor: a warm-started cross whose validation error exceeds ``retry_factor``
            times its ``eps`` is redone from a cold start.
        cache_policy: remember ``pi^k(s)`` per grid state within an iteration, so the ``n_v``
            value updates never recompute the argmax at a state already seen.
        kick_rank: rank enrichment per cross sweep (``None``: the cross default).
        slice_factor: the one-node-slice test of both crosses
            (:attr:`ttdp.tt.CrossConfig.slice_factor`); ``None`` keeps only the test over the
            whole grid. On axes of ~200 nodes each slice holds ~5 validation points, and the
            noisy per-slice estimates add pivots that the function does not need.
    """

    eps_v: float = 1e-3
    eps_a: float = 1e-3
    max_rank_v: int = 64
    max_rank_a: int = 64
    max_sweeps_v: int = 10
    max_sweeps_a: int = 10
    n_v: int = 1
    alpha: float = 1.0
    delta_max: float = 1e-4
    max_iterations: int = 100
    ttgo: TTGOConfig = field(default_factory=TTGOConfig)
    max_batch: int = 2**16
    dtype: torch.dtype = torch.float64
    device: str | None = None
    seed: int = 0
    reward_scaling: RewardScaling = RewardScaling.NONE
    warm_start: bool = True
    warm_rank_fraction: float = 0.5
    retry_factor: float = 10.0
    cache_policy: bool = True
    kick_rank: int | None = None
    slice_factor: float | None = 4.0

    def __post_init__(self) -> None:
        check_positive("eps_v", self.eps_v)
        check_positive("eps_a", self.eps_a)
        check_int("max_rank_v", self.max_rank_v, minimum=1)
        check_int("max_rank_a", self.max_rank_a, minimum=1)
        check_int("max_sweeps_v", self.max_sweeps_v, minimum=1)
        check_int("max_sweeps_a", self.max_sweeps_a, minimum=1)
        check_int("n_v", self.n_v, minimum=1)
        check_probability("alpha", self.alpha)
        if self.alpha == 0:
            raise ValueError("argument 'alpha': expected a number in (0, 1], got 0")
        check_positive("delta_max", self.delta_max, allow_zero=True)
        check_int("max_iterations", self.max_iterations, minimum=0)
        if self.ttgo is None:
            object.__setattr__(self, "ttgo", TTGOConfig())
        if not isinstance(self.ttgo, TTGOConfig):
            got = type(self.ttgo).__name__
            raise TypeError(f"argument 'ttgo': expected a TTGOConfig, got {got}")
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
        check_probability("warm_rank_fraction", self.warm_rank_fraction)
        if self.warm_rank_fraction == 0:
            raise ValueError("argument 'warm_rank_fraction': expected a number in (0, 1], got 0")
        check_positive("retry_factor", self.retry_factor)
        if self.kick_rank is not None:
            check_int("kick_rank", self.kick_rank, minimum=1)
        if self.slice_factor is not None:
            check_positive("slice_factor", self.slice_factor)
        for name in ("warm_start", "cache_policy"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"argument '{name}': expected a bool, got {getattr(self, name)!r}")

    def replace(self, **changes: Any) -> SolverConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict (dtype as a string, TTGO config as a dict)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "dtype":
                v = str(v).replace("torch.", "")
            elif f.name == "reward_scaling":
                v = v.value
            elif f.name == "ttgo":
                v = _jsonable(dataclasses.asdict(v))
            elif isinstance(v, float) and not math.isfinite(v):
                v = repr(v)
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SolverConfig:
        """Inverse of :meth:`to_dict` (missing fields take their defaults)."""
        d = dict(d)
        tt = d.pop("ttgo", None)
        ttgo = None
        if isinstance(tt, dict):
            names = {f.name for f in dataclasses.fields(TTGOConfig)}
            ttgo = TTGOConfig(**{k: v for k, v in tt.items() if k in names})
        return cls(ttgo=ttgo, **d)

    def check_resumable(self, other: dict[str, Any], what: str = "checkpoint") -> None:
        """Raise :class:`ConfigMismatch` if ``other`` (a :meth:`to_dict`) differs in a field
        that changes the iterates (anything but ``RESUME_FREE_FIELDS``)."""
        mine = self.to_dict()
        # A field the stored config lacks (written before the field existed) had its default.
        other = {**SolverConfig().to_dict(), **other}
        diff = sorted(
            k for k in set(mine) | set(other)
            if k not in RESUME_FREE_FIELDS and mine.get(k) != other.get(k)
        )
        if diff:
            parts = ", ".join(f"{k}: {other.get(k)!r} vs {mine.get(k)!r}" for k in diff)
            raise ConfigMismatch(
                f"the {what} was made with another solver configuration ({what} vs now: {parts})"
            )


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


SOLVER_PRESETS: dict[str, SolverConfig] = {
    # Small problems in tests: tight tolerances, few iterations.
    "tiny": SolverConfig(eps_v=1e-4, eps_a=1e-4, max_rank_v=32, max_rank_a=32, n_v=4,
                         delta_max=1e-4, max_iterations=50),
    "default": SolverConfig(),
    # The paper's settings: eps 1e-3, ranks up to 100, one value update, reward times dt.
    "paper": SolverConfig(eps_v=1e-3, eps_a=1e-3, max_rank_v=100, max_rank_a=100, n_v=1,
                          alpha=1.0, delta_max=1e-4, max_iterations=100,
                          reward_scaling=RewardScaling.DT, max_batch=10**5),
}
