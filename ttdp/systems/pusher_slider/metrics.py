"""Success criteria and episode metrics of the pushing evaluation protocol (spec section 8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..angles import wrap_angle
from .dynamics import check_states
from .params import PusherSliderParams
from .task import exits

__all__ = [
    "SuccessCriterion",
    "PRIMARY",
    "STRICT",
    "AUTHORS_SUCCESS",
    "in_tolerance",
    "in_domain",
    "FinalErrors",
    "final_errors",
    "EpisodeMetrics",
    "summarize",
]


@dataclass(frozen=True)
class SuccessCriterion:
    """A tolerance set around the goal pose ``(0, 0, 0)``.

    Attributes:
        name: label for reports.
        box: ``(|s_x| max, |s_y| max)`` [m], or ``None``.
        radius: ``||(s_x, s_y)||`` max [m], or ``None``.
        angle: ``|s_theta|`` max [rad].
        wrap: compare the wrapped angle (``False`` reproduces the authors' unwrapped test).
    """

    name: str
    box: tuple[float, float] | None
    radius: float | None
    angle: float
    wrap: bool = True


PRIMARY = SuccessCriterion("primary", box=(0.03, 0.03), radius=None, angle=math.radians(15.0))
"""[A]'s tolerances with the wrapped angle: |s_x|, |s_y| <= 3 cm, |wrap(s_theta)| <= 15 deg."""

STRICT = SuccessCriterion("strict", box=None, radius=0.02, angle=0.1)
"""||(s_x, s_y)|| <= 2 cm and |wrap(s_theta)| <= 0.1 rad."""

AUTHORS_SUCCESS = SuccessCriterion(
    "authors", box=(0.03, 0.03), radius=None, angle=math.radians(15.0), wrap=False
)
"""[A]'s literal test (angle not wrapped); for cross-checks only."""


def in_tolerance(states: torch.Tensor, criterion: SuccessCriterion = PRIMARY) -> torch.Tensor:
    """``(N,)`` bool: the block pose of ``states (N, 6)`` lies in the tolerance set."""
    x = check_states(states)
    th = wrap_angle(x[:, 2]) if criterion.wrap else x[:, 2]
    ok = th.abs() <= criterion.angle
    if criterion.box is not None:
        ok = ok & (x[:, 0].abs() <= criterion.box[0]) & (x[:, 1].abs() <= criterion.box[1])
    if criterion.radius is not None:
        ok = ok & (torch.linalg.vector_norm(x[:, :2], dim=1) <= criterion.radius)
    return ok


def in_domain(states: torch.Tensor, params: PusherSliderParams) -> torch.Tensor:
    """``(N,)`` bool: the block centre lies in the block domain (closed box); the complement of
    the task's :func:`~ttdp.systems.pusher_slider.task.exits`, the one definition of the domain
    that the policy's constraint uses too."""
    return ~exits(states, params)


@dataclass(frozen=True)
class FinalErrors:
    """Per-episode final errors, each ``(N,)`` float: ``x, y`` [m] (signed), ``position``
    ``||(s_x, s_y)||`` [m], ``theta`` ``wrap(s_theta)`` [rad] (signed)."""

    x: torch.Tensor
    y: torch.Tensor
    position: torch.Tensor
    theta: torch.Tensor


def final_errors(states: torch.Tensor) -> FinalErrors:
    """Errors of final states ``(N, 6)`` with respect to the goal ``(0, 0, 0)``."""
    x = check_states(states)
    return FinalErrors(
        x[:, 0], x[:, 1], torch.linalg.vector_norm(x[:, :2], dim=1), wrap_angle(x[:, 2])
    )


def _quantile(x: torch.Tensor, q: float) -> float:
    x = x[torch.isfinite(x)]
    return float("nan") if x.numel() == 0 else float(torch.quantile(x.double(), q))


@dataclass(frozen=True)
class EpisodeMetrics:
    """Summary of a batch of evaluation episodes (spec section 8).

    Attributes:
        n: number of episodes.
        success_rate: fraction with the final state in :data:`PRIMARY` and inside the domain.
        strict_success_rate: same with :data:`STRICT`.
        left_domain_rate: fraction whose block centre left the domain (failures).
        position_error_median: median final ``||(s_x, s_y)||`` [m].
        position_error_p95: 95th percentile [m].
        theta_error_median: median final ``|wrap(s_theta)|`` [rad].
        theta_error_p95: 95th percentile [rad].
        entry_time_median: median over successful episodes of the time [s] of the first
            entry into the primary set after which the state never leaves it (nan if none).
        entry_time_p95: 95th percentile [s].
        success: ``(N,)`` bool per episode (primary).
        strict_success: ``(N,)`` bool per episode.
        left_domain: ``(N,)`` bool per episode.
        entry_time: ``(N,)`` float [s], nan where the episode did not end in the set.
        errors: final errors per episode.
        switches_median: median number of face switches per episode (nan if not given).
        switches_mean: mean number of face switches per episode (nan if not given).
        return_median: median discounted return ``sum_t gamma^t R`` (nan if not given).
        return_mean: mean discounted return (nan if not given).
        switches: ``(N,)`` long face switches per episode, or ``None``.
        discounted_returns: ``(N,)`` float discounted return per episode, or ``None``.
    """

    n: int
    success_rate: float
    strict_success_rate: float
    left_domain_rate: float
    position_error_median: float
    position_error_p95: float
    theta_error_median: float
    theta_error_p95: float
    entry_time_median: float
    entry_time_p95: float
    success: torch.Tensor
    strict_success: torch.Tensor
    left_domain: torch.Tensor
    entry_time: torch.Tensor
    errors: FinalErrors
    switches_median: float = math.nan
    switches_mean: float = math.nan
    return_median: float = math.nan
    return_mean: float = math.nan
    switches: torch.Tensor | None = None
    discounted_returns: torch.Tensor | None = None

    def as_dict(self) -> dict[str, float]:
        """The scalar fields (for reports and JSON)."""
        keys = (
            "n", "success_rate", "strict_success_rate", "left_domain_rate",
            "position_error_median", "position_error_p95", "theta_error_median",
            "theta_error_p95", "entry_time_median", "entry_time_p95", "switches_median",
            "switches_mean", "return_median", "return_mean",
        )  # fmt: skip
        return {k: getattr(self, k) for k in keys}


def summarize(
    final_states: torch.Tensor,
    left_domain: torch.Tensor,
    entry_step: torch.Tensor,
    dt: float,
    *,
    switches: torch.Tensor | None = None,
    discounted_returns: torch.Tensor | None = None,
) -> EpisodeMetrics:
    """Metrics from per-episode outcomes.

    Args:
        final_states: ``(N, 6)`` last states (for episodes that left the domain: the first state
            outside it).
        left_domain: ``(N,)`` bool.
        entry_step: ``(N,)`` long step of the last entry into the primary set (``-1`` if the
            episode did not end in it).
        dt: time step [s].
        switches: optional ``(N,)`` face switches per episode.
        discounted_returns: optional ``(N,)`` discounted return per episode.

    Returns:
        :class:`EpisodeMetrics`.
    """
    x = check_states(final_states)
    left = left_domain.to(torch.bool)
    succ = in_tolerance(x, PRIMARY) & ~left
    strict = in_tolerance(x, STRICT) & ~left
    err = final_errors(x)
    entry = torch.where(
        succ & (entry_step >= 0), entry_step.to(x.dtype) * dt, torch.full_like(x[:, 0], math.nan)
    )
    n = x.shape[0]
    sw = None if switches is None else switches.reshape(-1).to(torch.long)
    ret = None if discounted_returns is None else discounted_returns.reshape(-1).to(x.dtype)
    for name, v in (("switches", sw), ("discounted_returns", ret)):
        if v is not None and v.shape[0] != n:
            raise ValueError(f"argument '{name}': expected shape ({n},), got {tuple(v.shape)}")
    return EpisodeMetrics(
        n=n,
        success_rate=float(succ.double().mean()),
        strict_success_rate=float(strict.double().mean()),
        left_domain_rate=float(left.double().mean()),
        position_error_median=_quantile(err.position, 0.5),
        position_error_p95=_quantile(err.position, 0.95),
        theta_error_median=_quantile(err.theta.abs(), 0.5),
        theta_error_p95=_quantile(err.theta.abs(), 0.95),
        entry_time_median=_quantile(entry, 0.5),
        entry_time_p95=_quantile(entry, 0.95),
        success=succ,
        strict_success=strict,
        left_domain=left,
        entry_time=entry,
        errors=err,
        switches_median=math.nan if sw is None else _quantile(sw.to(x.dtype), 0.5),
        switches_mean=math.nan if sw is None else float(sw.double().mean()),
        return_median=math.nan if ret is None else _quantile(ret, 0.5),
        return_mean=math.nan if ret is None else float(ret.double().mean()),
        switches=sw,
        discounted_returns=ret,
    )
