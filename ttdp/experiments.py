"""The paper's pushing experiments in simulation, and a run benchmark.

- :func:`run_experiments`: success rates on both initial-state sets side by side with the
  feedback baseline (:class:`~ttdp.sim.FeedbackPushBaseline`), success maps (where the starts
  succeed or fail), Fig. 2 (trajectories from four starts), Table I (reaching from ``q_s0``,
  with the added weight, with the disturbance) beside the paper's real-robot numbers, and
  whether the policy changes face after the disturbance. Writes ``report.md``,
  ``results.json`` and figures.
- :func:`bench_run`: time per iteration, policy latency, memory of a trained run.
"""

from __future__ import annotations

import json
import math
import resource
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from ._io import atomic_write_text
from .compare import COMPARISON_NOTES, compare_policies, comparison_markdown, summaries
from .episodes import (
    PolicyFn,
    episode_states,
    episode_summary,
    faces_around_disturbance,
    start_state,
)
from .presets import get_train_preset
from .runs import RunInfo, load_policy, read_history, read_run, train
from .sim import PAPER_DISTURBANCE, FeedbackPushBaseline, paper_initial_state, rollout
from .sim.rollout import episode_steps
from .systems.pusher_slider import with_load

__all__ = [
    "PAPER_TABLE_I",
    "FIG2_STARTS",
    "ExperimentReport",
    "run_experiments",
    "bench_run",
]

PAPER_TABLE_I = {
    "reaching": (-0.83, 1.07, -0.06),
    "with weight": (2.89, -1.04, -0.01),
    "with disturbance": (-4.78, -4.10, -0.04),
}
"""[P] Table I, real robot: final (x err [cm], y err [cm], theta err [rad])."""

FIG2_STARTS = (
    (0.35, 0.30, math.pi / 2),
    (-0.30, 0.35, -2.5),
    (-0.35, -0.30, math.pi),
    (0.30, -0.35, -math.pi / 3),
)
"""Four block starts for the Fig. 2 picture (pusher separated on face 0); [P] does not list its
starts, so these spread over the four quadrants with large turns."""


@dataclass(frozen=True)
class ExperimentReport:
    """Output of :func:`run_experiments`: the Markdown text, its path and the raw results."""

    markdown: str
    path: Path
    results: dict[str, Any]


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


TT_LABEL = "TT policy"
BASELINE_LABEL = "feedback baseline"


def run_experiments(
    policy: PolicyFn,
    run: RunInfo,
    out: str | Path,
    *,
    episodes: int = 1000,
    baseline: bool = True,
) -> ExperimentReport:
    """Run the paper's experiments in simulation and write a report with figures.

    Args:
        policy: the trained feedback law.
        run: the run (preset and model).
        out: output directory (created).
        episodes: episodes per initial-state set.
        baseline: also roll out :class:`~ttdp.sim.FeedbackPushBaseline` on the same starts
            and compare (table and success maps).

    Returns:
        :class:`ExperimentReport`.
    """
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    preset = run.preset
    results: dict[str, Any] = {"preset": preset.name, "run": str(run.path)}
    policies = {TT_LABEL: policy}
    if baseline:
        policies[BASELINE_LABEL] = FeedbackPushBaseline(preset.params)
    evals = compare_policies(policies, preset, episodes=episodes)
    table_cmp = summaries(evals)
    sets = {which: rows[TT_LABEL] for which, rows in table_cmp.items()}
    results["success"] = sets
    results["comparison"] = table_cmp

    from .viz import plot_success_maps, plot_trajectories

    for which in ("central", "full"):
        rows = [(e.policy, e.result.initial_states, e.result.metrics.success,
                 e.result.left_domain) for e in evals if e.which == which]
        plot_success_maps(rows, preset.params, path=outdir / f"success_map_{which}.png",
                          title=f"{which} set: outcome by start (s_x, s_y), |s_theta| and "
                                "distance to the domain edge")

    fig_eps = []
    for pose in FIG2_STARTS:
        r = rollout(policy, start_state(pose, preset.params), preset.params, record=True)
        fig_eps.append((episode_states(r), episode_summary(r)))
    plot_trajectories([e for e, _ in fig_eps], preset.params, path=outdir / "fig2_trajectories.png",
                      labels=[f"start {i + 1}" for i in range(len(fig_eps))],
                      title="closed-loop trajectories (face switches marked)")
    results["fig2"] = [s for _, s in fig_eps]

    table = {}
    x0 = paper_initial_state(preset.params)
    for name, params, dist in (
        ("reaching", preset.params, None),
        ("with weight", with_load(preset.params), None),
        ("with disturbance", preset.params, PAPER_DISTURBANCE),
    ):
        r = rollout(policy, x0.clone(), params, record=True, disturbance=dist)
        row = episode_summary(r)
        if dist is not None:
            row.update(faces_around_disturbance(r))
        table[name] = row
        slug = name.replace(" ", "_")
        plot_trajectories([episode_states(r)], params, path=outdir / f"table1_{slug}.png",
                          title=f"Table I: {name}")
    results["table_I"] = table

    lines = [
        f"# Pushing experiments in simulation (preset `{preset.name}`)",
        "",
        f"Run: `{run.path}`. Model: quasi-static pusher-slider (`docs/pusher_slider.md`), "
        f"dt = {preset.params.dt} s, episodes of {episode_steps(preset.params)} steps (50 s). "
        f"Reward mode: `{preset.params.reward.mode}`.",
        "",
        training_line(read_history(run)),
        "",
        f"## Success rate ({episodes} seeded starts per set; the paper reports 100%)",
        "",
        "| set | primary | strict | left domain | median pos. err (cm) | p95 pos. err (cm) "
        "| median angle err (rad) | median time to reach (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for which, m in sets.items():
        lines.append(
            f"| {which} | {_pct(m['success_rate'])} | {_pct(m['strict_success_rate'])} | "
            f"{_pct(m['left_domain_rate'])} | {100 * m['position_error_median']:.2f} | "
            f"{100 * m['position_error_p95']:.2f} | {m['theta_error_median']:.3f} | "
            f"{m['entry_time_median']:.1f} |"
        )
    lines += [
        "",
        "Primary: |x|, |y| <= 3 cm and |theta| <= 15 deg at the end; strict: "
        "||(x, y)|| <= 2 cm and |theta| <= 0.1 rad.",
        "",
        "## Against the feedback baseline" if baseline else "## Closed-loop summary",
        "",
        "The feedback baseline (`ttdp.sim.FeedbackPushBaseline`) is a hand-written full-state "
        "controller on the same model: off-centre pushes turn the block to theta = 0 while "
        "drifting it toward the goal, then pure pushes along the body axes place it."
        if baseline else "Baseline comparison skipped.",
        "",
        comparison_markdown(evals, reference=TT_LABEL),
        "",
        COMPARISON_NOTES,
        "",
        "## Success maps",
        "",
        "Where the starts succeed, fail inside the domain, or leave it; success rate against the "
        "start angle and the start's distance to the domain edge.",
        "",
        "![central set](success_map_central.png)",
        "",
        "![full set](success_map_full.png)",
        "",
        "## Table I: from q_s0 = (0.05 m, 0.16 m, 0)",
        "",
        "| experiment | sim x err (cm) | sim y err (cm) | sim theta err (rad) | success | "
        "paper (real robot) x / y (cm), theta (rad) |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in table.items():
        px, py, pt = PAPER_TABLE_I[name]
        lines.append(
            f"| {name} | {100 * row['x_err']:.2f} | {100 * row['y_err']:.2f} | "
            f"{row['theta_err']:.3f} | {row['success']} | {px} / {py}, {pt} |"
        )
    d = table["with disturbance"]
    lines += [
        "",
        "The weighted block carries 3x the block mass at d = (0.02, 0) m (spec 7b); the policy was "
        "trained on the nominal model. The disturbance adds (0.1 m, 0.03 m, pi/2) once the block "
        "has covered half the distance (spec 7c).",
        "",
        f"Face after the disturbance: before {d.get('face_before')}, after {d.get('face_after')}"
        f" -> changed face: {d.get('changed_face')} (the paper reports a change).",
        "",
        "## Fig. 2: trajectories from four starts",
        "",
        "![trajectories](fig2_trajectories.png)",
        "",
        "| start (x, y, theta) | final x / y (cm) | final theta (rad) | face switches | success |",
        "|---|---|---|---|---|",
    ]
    for pose, s in zip(FIG2_STARTS, results["fig2"], strict=True):
        lines.append(
            f"| ({pose[0]:.2f}, {pose[1]:.2f}, {pose[2]:.2f}) | {100 * s['x_err']:.2f} / "
            f"{100 * s['y_err']:.2f} | {s['theta_err']:.3f} | {s['switches']} | {s['success']} |"
        )
    md = "\n".join(lines) + "\n"
    path = outdir / "report.md"
    atomic_write_text(md, path)
    atomic_write_text(json.dumps(_jsonable(results), indent=1), outdir / "results.json")
    return ExperimentReport(md, path, results)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def training_line(history: dict[str, list[dict]]) -> str:
    """One sentence on a run's training time, from its ``history.json`` (the one source of the
    figure that the README and ``benchmarks/RESULTS.md`` quote)."""
    its, evs = history["iterations"], history["evaluations"]
    solve = sum(float(r["total_seconds"]) for r in its)
    evaluate = sum(float(r["seconds"]) for r in evs)
    eps = sorted({int(r["episodes"]) for r in evs})
    per = f" ({len(evs)} x {eps[0]} starts)" if len(eps) == 1 else ""
    return (f"Training: {len(its)} iterations, {solve:.0f} s of solver iterations and "
            f"{evaluate:.0f} s of periodic evaluations{per}, {solve + evaluate:.0f} s in all "
            "(from the run's `history.json`).")


def _median_seconds(fn: Callable[[], Any], repeats: int) -> float:
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def bench_run(path: str | Path | None = None) -> dict[str, Any]:
    """Time per iteration, policy latency and memory of a run.

    Args:
        path: a trained run directory; ``None`` trains the ``tiny`` preset in a temporary
            directory first.

    Returns:
        A flat dict of measurements (seconds, counts, bytes).
    """
    if path is None:
        with tempfile.TemporaryDirectory() as tmp:
            train(Path(tmp) / "run", get_train_preset("tiny"))
            return bench_run(Path(tmp) / "run")
    run = read_run(path)
    policy, _ = load_policy(path)
    hist = read_history(run)["iterations"]
    secs = [float(h["total_seconds"]) for h in hist]
    sol = policy.solution
    one = start_state((0.2, -0.1, 0.5), run.preset.params)
    x1000 = torch.cat([one] * 1000)
    x1000[:, :2] += torch.linspace(-0.2, 0.2, 1000, dtype=x1000.dtype)[:, None]
    rep = {
        "preset": run.preset.name,
        "iterations": len(hist),
        "seconds_per_iteration_mean": statistics.fmean(secs) if secs else float("nan"),
        "seconds_total": sum(secs),
        "rank_V_max": sol.V.max_rank,
        "rank_A_max": sol.A.max_rank,
        "policy_latency_1_state_ms": 1e3 * _median_seconds(lambda: policy.act(one), 100),
        "policy_latency_1000_states_ms": 1e3 * _median_seconds(lambda: policy.act(x1000), 5),
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "torch_threads": torch.get_num_threads(),
    }
    return rep
