"""Side-by-side closed-loop comparison of pushing policies (a trained one and baselines).

Each policy runs from the same seeded initial-state sets (spec section 8); per set and policy
the comparison keeps the primary and strict success, the median time to reach, the return of
the paper's reward as the DP scores it (discounted, times ``dt`` under the ``dt`` reward
scaling), the final errors and the number of face switches, and the per-episode outcomes for
success maps.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch

from .systems.pusher_slider.presets import PusherTrainPreset
from .systems.pusher_slider.protocol import evaluate_policy
from .systems.pusher_slider.rollout import RolloutResult

__all__ = [
    "COMPARISON_NOTES",
    "PolicyEvaluation",
    "compare_policies",
    "comparison_markdown",
    "return_scale",
    "summaries",
]

PolicyFn = Callable[[torch.Tensor], torch.Tensor]

COMPARISON_NOTES = (
    "Time to reach: the time of the last entry into the primary set, median over the episodes "
    "that end in it. Return: sum_t gamma^t k R(s_t, a_t) of the paper's reward over the 50 s "
    "episode, with the DP's discount gamma and reward factor k (dt under the `dt` scaling), so "
    "it is on the scale of the DP's value V(s_0); an episode that leaves the domain earns the "
    "idle reward of its exit pose for its remaining steps. Face switches: steps whose face "
    "differs from the previous one."
)
"""What the columns of :func:`comparison_markdown` mean (for reports)."""


def return_scale(preset: PusherTrainPreset) -> float:
    """Factor from the rollout's ``sum_t gamma^t R`` to the DP's value units (1 or ``dt``)."""
    return preset.solver.reward_scaling.factor(preset.params.dt)


@dataclass(frozen=True)
class PolicyEvaluation:
    """One policy on one initial-state set.

    Attributes:
        policy: label.
        which: ``"central"`` or ``"full"``.
        result: the rollouts (no trajectories).
        seconds: wall time of the rollouts [s].
        summary: the scalar metrics plus ``return_dp_mean`` / ``return_dp_median`` (the
            discounted return in the DP's value units) and ``seconds``.
    """

    policy: str
    which: str
    result: RolloutResult
    seconds: float
    summary: dict[str, float]


def compare_policies(
    policies: Mapping[str, PolicyFn],
    preset: PusherTrainPreset,
    *,
    episodes: int = 1000,
    sets: Sequence[str] = ("central", "full"),
    on_result: Callable[[PolicyEvaluation], None] | None = None,
) -> list[PolicyEvaluation]:
    """Roll out each policy on each initial-state set (same starts for every policy).

    Args:
        policies: label -> ``policy(states (N, 6)) -> actions (N, 3)``.
        preset: training preset (model, dt, discount and reward scaling).
        episodes: starts per set (a prefix of the seeded set of 1,000).
        sets: which sets, in order.
        on_result: called after each evaluation (progress output).

    Returns:
        One :class:`PolicyEvaluation` per (set, policy), sets outermost.
    """
    if not policies:
        raise ValueError("argument 'policies': expected at least one policy")
    scale = return_scale(preset)
    out = []
    for which in sets:
        for name, pol in policies.items():
            t0 = time.perf_counter()
            res = evaluate_policy(pol, preset, episodes=episodes, which=which)
            secs = time.perf_counter() - t0
            m = res.metrics
            summary = dict(m.as_dict(), return_dp_mean=scale * m.return_mean,
                           return_dp_median=scale * m.return_median, seconds=secs)
            ev = PolicyEvaluation(name, which, res, secs, summary)
            out.append(ev)
            if on_result is not None:
                on_result(ev)
    return out


def _f(x: float, fmt: str) -> str:
    return "n/a" if x != x else format(x, fmt)  # nan -> n/a


def comparison_markdown(evals: Sequence[PolicyEvaluation], reference: str | None = None) -> str:
    """A Markdown table of :func:`compare_policies` results, and per set the ratio of median
    times to reach and the return difference of ``reference`` (default: the first policy)
    against each other policy."""
    lines = [
        "| set | policy | primary | strict | left domain | median time to reach (s) | "
        "mean return | median final pos. err (mm) | median final angle err (rad) | "
        "median face switches |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for e in evals:
        s = e.summary
        lines.append(
            f"| {e.which} | {e.policy} | {100 * s['success_rate']:.1f}% | "
            f"{100 * s['strict_success_rate']:.1f}% | {100 * s['left_domain_rate']:.1f}% | "
            f"{_f(s['entry_time_median'], '.2f')} | {_f(s['return_dp_mean'], '.3f')} | "
            f"{_f(1000 * s['position_error_median'], '.2f')} | "
            f"{_f(s['theta_error_median'], '.3f')} | {_f(s['switches_median'], '.0f')} |"
        )
    ref = reference if reference is not None else (evals[0].policy if evals else None)
    notes = []
    for which in dict.fromkeys(e.which for e in evals):
        here = {e.policy: e.summary for e in evals if e.which == which}
        if ref not in here:
            continue
        r = here[ref]
        for name, s in here.items():
            if name == ref:
                continue
            t = r["entry_time_median"] / s["entry_time_median"]
            notes.append(
                f"- {which}: {ref} / {name} median time to reach {_f(t, '.2f')}x; mean return "
                f"{_f(r['return_dp_mean'], '.3f')} vs {_f(s['return_dp_mean'], '.3f')} "
                f"({'higher' if r['return_dp_mean'] >= s['return_dp_mean'] else 'lower'})."
            )
    text = "\n".join(lines)
    return text + ("\n\n" + "\n".join(notes) if notes else "")


def summaries(evals: Sequence[PolicyEvaluation]) -> dict[str, dict[str, dict[str, Any]]]:
    """``{set: {policy: summary}}`` (JSON-able apart from nan)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for e in evals:
        out.setdefault(e.which, {})[e.policy] = e.summary
    return out
