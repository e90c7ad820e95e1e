"""Pushing end to end: the trained TT policy against the hand-written baselines, plus training cost.

Usage::

    python benchmarks/bench_pushing.py RUN_DIR [--episodes 1000] [--threads 1] [--no-write]

``RUN_DIR`` is a run trained with ``ttdp train pusher --preset quick --out RUN_DIR`` (or any
preset). On the same seeded initial-state sets (spec section 8) it rolls out the TT policy,
:class:`ttdp.sim.FeedbackPushBaseline` (full-state feedback) and
:class:`ttdp.sim.CentrePushBaseline` (position only), prints the side-by-side table of
:func:`ttdp.compare.comparison_markdown` (success, time to reach, discounted return, final
errors, face switches), the training history (seconds per iteration, iterations until the
periodic evaluation first reached its best, ranks), the policy latency for 1 and 1,000 states,
and the peak memory, and writes the ``## Pushing`` section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import platform
import statistics

import torch
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.compare import COMPARISON_NOTES, compare_policies, comparison_markdown
from ttdp.experiments import bench_run, training_line
from ttdp.runs import load_policy, read_history
from ttdp.sim import CentrePushBaseline, FeedbackPushBaseline
from ttdp.sim.initial_states import initial_states
from ttdp.sim.metrics import PRIMARY

SECTION = "## Pushing"


def straight_line_times(which: str, episodes: int, params) -> torch.Tensor:
    """``(episodes,)`` s: distance from each start into the primary box at the top normal
    pusher speed (a straight centre push, no turning): a reference for the time to reach."""
    x = initial_states(which, n=episodes, params=params)
    gap = (x[:, :2].abs() - PRIMARY.box[0]).clamp(min=0.0).norm(dim=1)
    return gap / params.v_n_bounds[1]


def reach_reference(evals, episodes: int, params) -> str:
    """One line per set: the straight-line time and what 0.5x the feedback baseline means."""
    out = []
    for which in dict.fromkeys(e.which for e in evals):
        t = float(straight_line_times(which, episodes, params).median())
        here = {e.policy: e.summary["entry_time_median"] for e in evals if e.which == which}
        fb, tt = here.get("feedback baseline"), here.get("TT policy")
        out.append(
            f"- {which}: straight-line time at {params.v_n_bounds[1]:g} m/s, median {t:.2f} s; "
            f"TT policy {tt:.2f} s ({tt / t:.2f}x it); 0.5x the feedback baseline would be "
            f"{0.5 * fb:.2f} s ({0.5 * fb / t:.2f}x it)."
        )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    policy, run = load_policy(a.run)
    policies = {
        "TT policy": policy,
        "feedback baseline": FeedbackPushBaseline(run.preset.params),
        "centre-push baseline": CentrePushBaseline(run.preset.params),
    }

    def progress(e):
        m = e.result.metrics
        print(f"{e.which:8s} {e.policy:22s} success {100 * m.success_rate:5.1f}%  strict "
              f"{100 * m.strict_success_rate:5.1f}%  left {100 * m.left_domain_rate:4.1f}%  "
              f"({e.seconds:.1f} s)", flush=True)

    evals = compare_policies(policies, run.preset, episodes=a.episodes, on_result=progress)
    hist = read_history(run)
    its, evs = hist["iterations"], hist["evaluations"]
    secs = [float(r["total_seconds"]) for r in its]
    best = max((e["success_rate"] for e in evs), default=float("nan"))
    first_best = next((e["iteration"] for e in evs if e["success_rate"] == best), None)
    first_100 = next((e["iteration"] for e in evs if e["success_rate"] >= 1.0), None)
    rep = bench_run(a.run)
    lines = [
        f"`python benchmarks/bench_pushing.py {a.run} --episodes {a.episodes} --threads "
        f"{a.threads}`: torch {torch.__version__}, {a.threads} thread(s), {platform.machine()}, "
        f"preset `{run.preset.name}` (state grid {run.preset.grids.state.shape}, action grid "
        f"{run.preset.grids.action.shape}).",
        "",
        f"Closed-loop success on {a.episodes} seeded starts per set (spec section 8; 50 s "
        "episodes; primary: |x|,|y| <= 3 cm and |theta| <= 15 deg; strict: ||(x,y)|| <= 2 cm "
        "and |theta| <= 0.1 rad):",
        "",
        comparison_markdown(evals, reference="TT policy"),
        "",
        "Time to reach against the shortest conceivable push (the block's centre does not "
        "outrun the pusher's normal speed on a straight centre push; every start also has an "
        "angle of up to pi to correct, which this ignores):",
        "",
        reach_reference(evals, a.episodes, run.preset.params),
        "",
        COMPARISON_NOTES + " Rollout wall times (s, this process, "
        f"{a.threads} thread(s)): "
        + ", ".join(f"{e.which} {e.policy} {e.seconds:.1f}" for e in evals) + ".",
    ]
    lines += [
        "",
        training_line(hist) + " "
        f"{statistics.fmean(secs) if secs else float('nan'):.2f} s per iteration (median "
        f"{statistics.median(secs) if secs else float('nan'):.2f} s), final ranks V "
        f"{max(its[-1]['ranks_v']) if its else '?'} / A {max(its[-1]['ranks_a']) if its else '?'}"
        f". Periodic evaluation (100 full-domain starts): best {100 * best:.0f}% first at "
        f"iteration {first_best}; 100% reached: {first_100 if first_100 else 'never'}.",
        "",
        "Periodic evaluations: "
        + ", ".join(f"it {e['iteration']}: {100 * e['success_rate']:.0f}%" for e in evs),
        "",
        f"Policy latency (TTGO on A, float64, {a.threads} thread): one state "
        f"{rep['policy_latency_1_state_ms']:.2f} ms, 1,000 states "
        f"{rep['policy_latency_1000_states_ms']:.1f} ms; peak RSS of this process "
        f"{rep['peak_rss_MB']:.0f} MB.",
    ]
    text = "\n".join(lines)
    print(text)
    if not a.no_write:
        write_section(SECTION, text)


if __name__ == "__main__":
    main()
