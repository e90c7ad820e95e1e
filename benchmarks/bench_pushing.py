"""Pushing end to end: the trained TT policy against the centre-push baseline, plus training cost.

Usage::

    python benchmarks/bench_pushing.py RUN_DIR [--episodes 1000] [--threads 1] [--no-write]

``RUN_DIR`` is a run trained with ``ttdp train pusher --preset quick --out RUN_DIR`` (or any
preset). On the same seeded initial-state sets (spec section 8) it rolls out the TT policy and
:class:`ttdp.sim.CentrePushBaseline`, prints success rates and their ratio, the training history
(seconds per iteration, iterations until the periodic evaluation first reached its best, ranks),
the policy latency for 1 and 1,000 states, and the peak memory, and writes the ``## Pushing``
section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.experiments import bench_run
from ttdp.runs import evaluate_policy, load_policy, read_history
from ttdp.sim import CentrePushBaseline

SECTION = "## Pushing"




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    policy, run = load_policy(a.run)
    baseline = CentrePushBaseline(run.preset.params)
    rows = []
    for which in ("central", "full"):
        for name, pol in (("TT policy", policy), ("centre-push baseline", baseline)):
            t0 = time.perf_counter()
            m = evaluate_policy(pol, run.preset, episodes=a.episodes, which=which).metrics
            rows.append((which, name, m, time.perf_counter() - t0))
            print(f"{which:8s} {name:22s} success {100 * m.success_rate:5.1f}%  strict "
                  f"{100 * m.strict_success_rate:5.1f}%  left {100 * m.left_domain_rate:4.1f}%  "
                  f"({time.perf_counter() - t0:.1f} s)", flush=True)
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
        "| set | policy | primary | strict | left domain | median pos. err (cm) | "
        "p95 pos. err (cm) | median angle err (rad) | rollout s |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for which, name, m, s in rows:
        lines.append(
            f"| {which} | {name} | {100 * m.success_rate:.1f}% | {100 * m.strict_success_rate:.1f}%"
            f" | {100 * m.left_domain_rate:.1f}% | {100 * m.position_error_median:.2f} | "
            f"{100 * m.position_error_p95:.2f} | {m.theta_error_median:.3f} | {s:.1f} |"
        )
    for which in ("central", "full"):
        tt = next(m for w, n, m, _ in rows if w == which and n == "TT policy")
        bl = next(m for w, n, m, _ in rows if w == which and n != "TT policy")
        ratio = tt.success_rate / bl.success_rate if bl.success_rate > 0 else float("inf")
        lines.append(f"\nTT / baseline success ratio ({which}): {ratio:.2f}")
    lines += [
        "",
        f"Training: {len(its)} iterations, {sum(secs):.0f} s in all, "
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
