"""The paper's pushing experiments in simulation, single-episode simulation, and a run benchmark.

- :func:`run_experiments`: success rates on both initial-state sets side by side with the
  feedback baseline (:class:`~ttdp.sim.FeedbackPushBaseline`), success maps (where the starts
  succeed or fail), Fig. 2 (trajectories from four starts), Table I (reaching from ``q_s0``,
  with the added weight, with the disturbance) beside the paper's real-robot numbers, and
  whether the policy changes face after the disturbance. Writes ``report.md``,
  ``results.json`` and figures.
- :func:`simulate_episode`: one closed-loop episode, optionally drawn to PNG and GIF.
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
from .presets import PusherTrainPreset, get_train_preset
from .runs import RunInfo, load_policy, read_history, read_run, train
from .sim import PAPER_DISTURBANCE, FeedbackPushBaseline, paper_initial_state, rollout
from .sim.rollout import RolloutResult, episode_steps
from .systems.pusher_slider import with_load

__all__ = [
    "PAPER_TABLE_I",
    "FIG2_STARTS",
    "ExperimentReport",
    "simulate_episode",
    "run_experiments",
    "bench_run",
]

PolicyFn = Callable[[torch.Tensor], torch.Tensor]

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


def _start(pose: tuple[float, float, float], params) -> torch.Tensor:
    x = paper_initial_state(params).clone()
    x[0, :3] = torch.tensor(pose, dtype=x.dtype)
    return x


def _episode_summary(res: RolloutResult, i: int = 0) -> dict[str, Any]:
    f = res.final_states[i]
    th = float(torch.remainder(f[2] + math.pi, 2 * math.pi) - math.pi)
    out = {
        "x_err": float(f[0]),
        "y_err": float(f[1]),
        "theta_err": th,
        "success": bool(res.metrics.success[i]),
        "strict_success": bool(res.metrics.strict_success[i]),
        "left_domain": bool(res.left_domain[i]),
        "switches": int(res.switches[i]),
        "entry_time": float(res.metrics.entry_time[i]),
    }
    if res.disturbed_step is not None and int(res.disturbed_step[i]) >= 0:
        out["disturbed_step"] = int(res.disturbed_step[i])
    return out


def _episode_states(res: RolloutResult, i: int = 0) -> torch.Tensor:
    n = int(res.exit_step[i]) if int(res.exit_step[i]) >= 0 else res.n_steps
    return res.states[: n + 1, i]


def _faces_around_disturbance(res: RolloutResult, i: int = 0) -> dict[str, Any]:
    """Face used in the steps before and after the disturbance (``c_n`` of the actions)."""
    k = int(res.disturbed_step[i])
    if k < 0 or res.actions is None:
        return {"face_before": None, "face_after": None, "changed_face": None}
    acts = res.actions[:, i, 2]
    before = int(acts[max(k - 1, 0)])
    after_acts = acts[k : k + 40]
    changed = after_acts[after_acts != before]
    after = int(changed[0]) if changed.numel() else before
    return {"face_before": before, "face_after": after, "changed_face": after != before}


def simulate_episode(
    policy: PolicyFn,
    preset: PusherTrainPreset,
    init: tuple[float, float, float],
    *,
    weight: bool = False,
    disturb: bool = False,
    seconds: float = 50.0,
    gif: str | None = None,
    png: str | None = None,
) -> dict[str, Any]:
    """One closed-loop episode from block pose ``init`` (pusher separated on face 0).

    Args:
        policy: ``(N, 6) -> (N, 3)``.
        preset: training preset (nominal model).
        init: ``(x [m], y [m], theta [rad])``.
        weight: evaluate on the model with the off-centre weight (spec 7b).
        disturb: apply the mid-run disturbance (spec 7c).
        seconds: episode length [s].
        gif: write an animation there. png: write a trajectory figure there.

    Returns:
        Final errors [m, m, rad], success flags, face switches, the files written.
    """
    if len(init) != 3 or not all(math.isfinite(float(v)) for v in init):
        raise ValueError(
            f"argument 'init': expected three finite numbers (x, y, theta), got {init}"
        )
    params = with_load(preset.params) if weight else preset.params
    lo, hi = params.s_x_bounds
    if not (lo <= init[0] <= hi and params.s_y_bounds[0] <= init[1] <= params.s_y_bounds[1]):
        raise ValueError(f"argument 'init': block position {init[:2]} is outside the domain")
    res = rollout(policy, _start(init, params), params, episode_steps(params, seconds),
                  record=True, disturbance=PAPER_DISTURBANCE if disturb else None)
    out = _episode_summary(res)
    if disturb:
        out.update(_faces_around_disturbance(res))
    states = _episode_states(res)
    if png:
        from .viz import plot_trajectories

        title = f"start {tuple(round(v, 3) for v in init)}"
        plot_trajectories([states], params, path=png, title=title)
        out["png"] = png
    if gif:
        from .viz import animate_episode

        animate_episode(states, params, gif)
        out["gif"] = gif
    return out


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
        r = rollout(policy, _start(pose, preset.params), preset.params, record=True)
        fig_eps.append((_episode_states(r), _episode_summary(r)))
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
        row = _episode_summary(r)
        if dist is not None:
            row.update(_faces_around_disturbance(r))
        table[name] = row
        slug = name.replace(" ", "_")
        plot_trajectories([_episode_states(r)], params, path=outdir / f"table1_{slug}.png",
                          title=f"Table I: {name}")
    results["table_I"] = table

    lines = [
        f"# Pushing experiments in simulation (preset `{preset.name}`)",
        "",
        f"Run: `{run.path}`. Model: quasi-static pusher-slider (spec), dt = {preset.params.dt} s, "
        f"episodes of {episode_steps(preset.params)} steps (50 s). Reward mode: "
        f"`{preset.params.reward.mode}`.",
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
    one = _start((0.2, -0.1, 0.5), run.preset.params)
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
