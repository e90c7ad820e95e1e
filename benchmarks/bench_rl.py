"""RL baselines (Stable-Baselines3 PPO, SAC; sb3-contrib QR-DQN) against the DP policy on the same
task, budget and evaluation protocol (needs the ``rl`` and ``plot`` extras).

Usage::

    python benchmarks/bench_rl.py --dp-run RUN_DIR [--budget-seconds S] [--multiplier 1]
        [--configs "PPO,SAC tuned"] [--seeds 0,1] [--jobs 2]
    python benchmarks/bench_rl.py --dp-run RUN_DIR --render      # table + figure only

``RUN_DIR`` is the DP run (``ttdp train pusher --preset quick --out RUN_DIR``): its preset gives
the model, ``dt`` and the action grid of the discrete agents; its policy is re-evaluated for the
DP row, and its ``history.json`` gives the DP's learning curve. The training budget is
``--budget-seconds`` (default: the DP run's recorded wall time) times ``--multiplier``, charged
on each agent's CPU clock (see ``benchmarks/_rl_train.py``). Each agent trains in its own process
with one torch thread; results are merged into ``benchmarks/bench_rl.json`` as they finish, so a
later call adds rows. ``--render`` writes the ``## RL baselines`` section of
``benchmarks/RESULTS.md`` and ``docs/rl_baselines.png``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import torch  # noqa: E402
from _results import write_section  # noqa: E402
from _rl_train import CONFIGS, median_seconds, summary, train_agent  # noqa: E402

from ttdp._io import atomic_write_text  # noqa: E402
from ttdp.deploy import load_runtime  # noqa: E402
from ttdp.runs import read_history, read_run  # noqa: E402
from ttdp.sim import initial_states  # noqa: E402
from ttdp.systems.pusher_slider import evaluate_policy  # noqa: E402

SECTION = "## RL baselines"
ROOT = Path(__file__).resolve().parents[1]
JSON = Path(__file__).with_name("bench_rl.json")
FIGURE = ROOT / "docs" / "rl_baselines.png"


def _load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {"runs": {}, "dp": None}


def _save(data: dict, path: Path) -> None:
    atomic_write_text(json.dumps(data, indent=1), path)


def _job(args: tuple) -> dict:
    name, seed, dp_run, budget, mult = args
    os.environ["OMP_NUM_THREADS"] = "1"
    torch.set_num_threads(1)
    out = train_agent(CONFIGS[name], seed, dp_run, budget * mult)
    out["multiplier"] = mult
    return out


def throughput(seconds: float = 3.0) -> list[dict]:
    """Random-action env steps per second of the VecEnv backends (same process, 1 thread)."""
    import numpy as np

    from ttdp.sim.rl import BoxActions
    from ttdp.sim.rl_envs import make_vec_env

    rows = []
    for backend, n in (("torch", 1), ("torch", 8), ("torch", 64), ("torch", 256),
                       ("dummy", 8), ("subproc", 2), ("subproc", 8)):
        env = make_vec_env(BoxActions(), n, backend=backend, seed=0)
        env.reset()
        rng = np.random.default_rng(0)
        a = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        k, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            env.step(a)
            k += n
        rows.append({"backend": backend, "n_envs": n,
                     "steps_per_s": k / (time.perf_counter() - t0),
                     "load": os.getloadavg()[0]})
        env.close()
        print(rows[-1], flush=True)
    return rows


def dp_row(dp_run: str, episodes: int) -> dict:
    """Evaluation of the DP run's policy with the same protocol and fields as the agents.

    The policy is the lean runtime (:func:`ttdp.deploy.load_runtime`, exact argmax over the
    action grid), what ``ttdp evaluate`` runs and what a robot would call."""
    policy, run = load_runtime(dp_run)
    h = read_history(run)
    it_s = [float(r["total_seconds"]) for r in h["iterations"]]
    out = {"run": str(run.path), "preset": run.preset.name, "iterations": len(it_s),
           "train_wall_s": sum(it_s) + sum(float(e["seconds"]) for e in h["evaluations"]),
           "iterations_wall_s": sum(it_s)}  # fmt: skip
    for which in ("central", "full"):
        res = evaluate_policy(policy, run.preset, episodes=episodes, which=which)
        out[which] = summary(res, run.preset.params.dt)
    x = initial_states("full", 1000, params=run.preset.params)
    out["latency_1_ms"] = 1e3 * median_seconds(lambda: policy(x[:1]), 100)
    out["latency_1000_ms"] = 1e3 * median_seconds(lambda: policy(x), 5)
    # learning curve: periodic evaluations against iteration time (evaluations excluded, as
    # for the agents) and model evaluations (the DP's counterpart of environment steps)
    cum_t, cum_n, t, n = {}, {}, 0.0, 0
    for r in h["iterations"]:
        t += float(r["total_seconds"])
        n += int(r["evaluations"].get("value", 0)) + int(r["evaluations"].get("advantage", 0))
        cum_t[r["iteration"]], cum_n[r["iteration"]] = t, n
    out["curve"] = [{"iteration": e["iteration"], "wall_s": cum_t[e["iteration"]],
                     "model_evals": cum_n[e["iteration"]], "success": e["success_rate"]}
                    for e in h["evaluations"] if e["iteration"] in cum_t]  # fmt: skip
    return out


def _agg(vals: list[float | None], pct: bool = False, digits: int = 2) -> str:
    v = [x for x in vals if x is not None]
    if not v:
        return "–"
    f = (lambda x: f"{100 * x:.1f}%") if pct else (lambda x: f"{x:.{digits}f}")
    if len(v) == 1:
        return f(v[0])
    return f"{f(statistics.mean(v))} ({f(min(v))}–{f(max(v))})"


def render(data: dict, budget: float, cpu_note: str) -> str:
    """Markdown of the section: setup, table, notes (numbers only from ``data``)."""
    dp = data["dp"]
    groups: dict[tuple[str, float], list[dict]] = {}
    for r in data["runs"].values():
        groups.setdefault((r["config"], r["multiplier"]), []).append(r)
    order = list(CONFIGS)
    keys = sorted(groups, key=lambda k: (k[1], order.index(k[0]) if k[0] in order else 99))
    head = ("| method | budget | seeds | success central | success full | strict full | "
            "median time to reach (s) | return | final pos. err (cm) | final angle err (rad) | "
            "latency 1 / 1000 states (ms) | training wall (s) | training CPU (s) | env steps | "
            "load |")  # fmt: skip
    lines = [head, "|" + "---|" * 15]
    f = dp["full"]
    lines.append(
        f"| DP (TT, `{dp['preset']}` preset) | its own | 1 | {100 * dp['central']['success']:.1f}% "
        f"| {100 * f['success']:.1f}% | {100 * f['strict']:.1f}% | {f['entry_time_median']:.1f} "
        f"| {f['return_mean']:.2f} | {100 * f['position_error_median']:.2f} | "
        f"{f['theta_error_median']:.3f} | {dp['latency_1_ms']:.2f} / {dp['latency_1000_ms']:.1f} "
        f"| {dp['train_wall_s']:.0f} | {cpu_note} | – | – |"
    )
    for name, mult in keys:
        rs = sorted(groups[(name, mult)], key=lambda r: r["seed"])
        c, fu = [r["central"] for r in rs], [r["full"] for r in rs]
        lat1 = statistics.mean(r["latency_1_ms"] for r in rs)
        lat1k = statistics.mean(r["latency_1000_ms"] for r in rs)
        lines.append(
            f"| {name} | {mult:g}x | {len(rs)} | {_agg([x['success'] for x in c], True)} | "
            f"{_agg([x['success'] for x in fu], True)} | {_agg([x['strict'] for x in fu], True)} "
            f"| {_agg([x['entry_time_median'] for x in fu], digits=1)} | "
            f"{_agg([x['return_mean'] for x in fu])} | "
            f"{_agg([100 * x['position_error_median'] for x in fu])} | "
            f"{_agg([x['theta_error_median'] for x in fu], digits=3)} | {lat1:.2f} / {lat1k:.1f} "
            f"| {statistics.mean(r['train_wall_s'] for r in rs):.0f} | "
            f"{statistics.mean(r['train_cpu_s'] for r in rs):.0f} | "
            f"{statistics.mean(r['steps'] for r in rs):,.0f} | "
            f"{statistics.mean(r['load_mean'] for r in rs):.1f} |"
        )
    eps = sorted({r["full"]["n"] for r in data["runs"].values()})
    best = max(keys, key=lambda k: statistics.mean(r["full"]["success"] for r in groups[k]),
               default=None)
    if best is not None:
        rs = groups[best]
        sf = statistics.mean(r["full"]["success"] for r in rs)
        sc = statistics.mean(r["central"]["success"] for r in rs)
        verdict = ("matches or beats" if sf >= f["success"] or sc >= dp["central"]["success"]
                   else "stays below")
        lines.append(
            f"\nBest agent on the full set: {best[0]} at {best[1]:g}x the budget, "
            f"{100 * sc:.1f}% central / {100 * sf:.1f}% full (mean over {len(rs)} seed(s)); it "
            f"{verdict} the DP ({100 * dp['central']['success']:.1f}% / {100 * f['success']:.1f}%)."
        )
    return "\n".join(lines) + "\n", eps


def figure(data: dict, path: Path, budget: float) -> None:
    """Success (full domain, 100 starts) vs training wall time and vs env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    dp = data["dp"]
    # the agents' clock is their CPU time; the DP's history holds wall times, so scale them by
    # the DP run's measured CPU / wall ratio when it is known (same machine, shared load)
    scale = dp["cpu_s"] / dp["train_wall_s"] if dp.get("cpu_s") else 1.0
    xs = [scale * p["wall_s"] for p in dp["curve"]]
    ys = [100 * p["success"] for p in dp["curve"]]
    a1.plot(xs, ys, "k-o", lw=2, label=f"DP ({dp['preset']})")
    a2.plot([p["model_evals"] for p in dp["curve"]], ys, "k-o", lw=2,
            label="DP (x: model evaluations)")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    names = list(CONFIGS)
    for r in sorted(data["runs"].values(), key=lambda r: (r["config"], r["seed"])):
        col = colours[names.index(r["config"]) % len(colours)] if r["config"] in names else "grey"
        ls = {1: "-", 3: "-."}.get(r["multiplier"], "--")  # budget multiple
        lab = f"{r['config']}" + ("" if r["multiplier"] == 1 else f" {r['multiplier']:g}x")
        lab = lab if r["seed"] == min(q["seed"] for q in data["runs"].values()
                                      if q["config"] == r["config"]) else None
        y = [100 * p["success"] for p in r["curve"]]
        a1.plot([p["cpu_s"] for p in r["curve"]], y, ls, color=col, alpha=0.8, label=lab)
        a2.plot([max(p["steps"], 1) for p in r["curve"]], y, ls, color=col, alpha=0.8, label=lab)
    a1.axvline(budget, color="grey", ls=":", lw=1)
    a1.set_xlabel("training time [CPU s, one core; evaluations excluded]"
                  + ("" if scale == 1.0 else "\nDP: its wall times x its CPU/wall ratio"))
    a2.set_xlabel("environment steps (RL) / model evaluations (DP)")
    a2.set_xscale("log")
    for a in (a1, a2):
        a.set_ylabel("success, periodic full-domain starts [%]")
        a.set_ylim(-3, 103)
        a.grid(alpha=0.3)
    a2.legend(fontsize=7, loc="center left")
    fig.suptitle("Pushing: RL baselines vs TT-DP (periodic evaluation, primary success)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dp-run", required=True, metavar="RUN_DIR")
    ap.add_argument("--budget-seconds", type=float, default=None)
    ap.add_argument("--multiplier", type=float, default=1.0)
    ap.add_argument("--configs", default=",".join(CONFIGS))
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", type=Path, default=JSON)
    ap.add_argument("--episodes", type=int, default=1000, help="DP evaluation starts per set")
    ap.add_argument("--render", action="store_true", help="only the table and the figure")
    ap.add_argument("--throughput", action="store_true",
                    help="only measure env steps/s of the VecEnv backends")
    ap.add_argument("--dp-cpu-seconds", type=float, default=None,
                    help="the DP training's CPU time (from /usr/bin/time), for the table")
    ap.add_argument("--note", action="append", default=None,
                    help="a note under the table (repeatable; kept in the JSON for re-renders)")
    ap.add_argument("--refresh-dp", action="store_true",
                    help="re-evaluate the DP run even if bench_rl.json holds its row")
    a = ap.parse_args()
    torch.set_num_threads(1)
    run = read_run(a.dp_run)
    data = _load(a.json)
    if a.budget_seconds is None:
        h = read_history(run)
        a.budget_seconds = sum(float(r["total_seconds"]) for r in h["iterations"]) + sum(
            float(e["seconds"]) for e in h["evaluations"]
        )
    if a.throughput:
        data["throughput"] = throughput()
        _save(data, a.json)
        return
    if not a.render:
        names = [s.strip() for s in a.configs.split(",") if s.strip()]
        bad = [n for n in names if n not in CONFIGS]
        if bad:
            ap.error(f"unknown configs {bad}; known: {list(CONFIGS)}")
        jobs = [(n, int(s), a.dp_run, a.budget_seconds, a.multiplier)
                for s in a.seeds.split(",") for n in names]  # fmt: skip
        ctx = mp.get_context("spawn")
        with ctx.Pool(a.jobs, maxtasksperchild=1) as pool:
            for out in pool.imap_unordered(_job, jobs):
                data = _load(a.json)  # another bench process may have added rows
                data["runs"][f"{out['config']}|{out['seed']}|{out['multiplier']:g}"] = out
                _save(data, a.json)
                print(f"{out['config']} seed {out['seed']} {out['multiplier']:g}x: "
                      f"{out['steps']:,} steps, {out['train_cpu_s']:.0f} s CPU, "
                      f"{out['train_wall_s']:.0f} s wall; success central "
                      f"{100 * out['central']['success']:.1f}% full "
                      f"{100 * out['full']['success']:.1f}%", flush=True)
        return
    sol = run.path / "solution.pt"
    stamp = sol.stat().st_mtime if sol.exists() else None
    old = data.get("dp") or {}
    if a.refresh_dp or old.get("run") != str(run.path) or old.get("solution_mtime") != stamp \
            or old.get("central", {}).get("n") != a.episodes:
        t0 = time.perf_counter()
        data["dp"] = dp_row(a.dp_run, a.episodes)
        data["dp"]["solution_mtime"] = stamp
        print(f"DP evaluated in {time.perf_counter() - t0:.0f} s", flush=True)
    if a.dp_cpu_seconds is not None:
        data["dp"]["cpu_s"] = a.dp_cpu_seconds
    dp, data = data["dp"], _load(a.json)  # training processes may have added rows meanwhile
    data["dp"] = dp
    _save(data, a.json)
    cpu = f"{data['dp']['cpu_s']:.0f}" if data["dp"].get("cpu_s") else "–"
    table, eps = render(data, a.budget_seconds, cpu)
    figure(data, FIGURE, a.budget_seconds)
    head = (
        f"`python benchmarks/bench_rl.py --dp-run RUN_DIR --budget-seconds "
        f"{a.budget_seconds:.0f}` (then `--render`): torch {torch.__version__}, 1 thread per "
        f"process, {platform.machine()}, {os.cpu_count()} cores shared with other jobs "
        f"(`load` = mean 1-min load average during training). Final evaluation: "
        f"{', '.join(map(str, eps))} seeded starts per set for the agents, {a.episodes} for the "
        f"DP, 50 s episodes, through `ttdp.runs.evaluate_policy` (the code behind `ttdp "
        f"evaluate`). Success/strict/return/errors on the full set unless named; agents: mean "
        f"(min–max) over seeds. Learning curves: `docs/rl_baselines.png`.\n"
    )
    tp = ""
    if data.get("throughput"):
        rows = data["throughput"]
        ref = next((r["steps_per_s"] for r in rows if r["backend"] == "dummy"), None)
        tp = ("\nEnv throughput (`--throughput`: random actions, steps/s summed over envs, "
              "one process; `subproc` adds its workers): "
              + ", ".join(f"{r['backend']} x{r['n_envs']}: {r['steps_per_s']:,.0f}"
                          + (f" ({r['steps_per_s'] / ref:.0f}x dummy)" if ref else "")
                          for r in rows)
              + f"; load {statistics.mean(r['load'] for r in rows):.1f}.\n")
    if a.note:
        data = _load(a.json)
        data["notes"] = a.note
        _save(data, a.json)
    notes = "".join(f"\n- {n}" for n in data.get("notes", []))
    notes = f"\nNotes:\n{notes}\n" if notes else ""
    write_section(SECTION, head + "\n" + table + tp + notes)
    print(head + "\n" + table + tp + notes)


if __name__ == "__main__":
    main()
