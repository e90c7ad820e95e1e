"""Solver benchmark: TT value iteration (``ttdp.dp.solve``) vs dense value iteration.

For each reference problem (pendulum, point mass with obstacle, hybrid toy, cart-pole) and the
pusher-slider, at growing grids, both methods run in the same invocation, each in a fresh
subprocess so that its peak memory can be read (``VmHWM`` minus the resident size just before
the solve). Reported: wall time, extra peak memory, iterations, TT ranks and stored bytes, and
the relative L2 error of the TT value function against the dense one on the grid. The dense
method stops at a memory limit (its transition table is ``states x actions x corners``); beyond
it only the TT runs.

Dense: ``DenseConfig(n_eval=10, tol=1e-8, memory_limit=--dense-gib)``. TT: each system's
``tiny`` solver preset with the rank caps given below (``BENCH``); the pusher-slider uses the
``quick`` training preset's solver.

Usage: ``python benchmarks/bench_solve.py [--threads 1] [--quick] [--no-write]
[--timeout 600] [--dense-gib 4] [--systems NAME ...]``. Stores the measurements per system in
``benchmarks/bench_solve.json`` and writes the ``## Solver`` section of benchmarks/RESULTS.md
from all stored systems.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp._io import atomic_write_text

SECTION = "## Solver"
RAW = Path(__file__).with_name("bench_solve.json")

# Per system: its registered task and preset, the preset changes per size, solver overrides.
# Sizes grow ~2x per state axis. A size is applied to the preset by `resize` (default: replace
# the preset's fields), so the worker below treats every task alike.
BENCH: dict[str, dict] = {
    "pendulum": {
        "task": "pendulum",
        "preset": "tiny",
        "sizes": [
            dict(n_theta=31, n_omega=31, n_torque=11),
            dict(n_theta=61, n_omega=61, n_torque=21),
            dict(n_theta=121, n_omega=121, n_torque=41),
            dict(n_theta=241, n_omega=241, n_torque=81),
        ],
        "solver": dict(value=dict(max_rank=256), advantage=dict(max_rank=256)),
    },
    "point_mass": {
        "task": "point_mass",
        "preset": "tiny",
        "sizes": [
            dict(n_pos=31, n_vel=9),
            dict(n_pos=61, n_vel=17),
            dict(n_pos=121, n_vel=33),
            dict(n_pos=241, n_vel=65),
        ],
        "solver": dict(value=dict(max_rank=256), advantage=dict(max_rank=256)),
    },
    "hybrid_toy": {
        "task": "hybrid_toy",
        "preset": "tiny",
        "sizes": [
            dict(n_pos=31, n_speed=6),
            dict(n_pos=61, n_speed=11),
            dict(n_pos=121, n_speed=21),
            dict(n_pos=241, n_speed=41),
            dict(n_pos=481, n_speed=81),
        ],
        "solver": dict(value=dict(max_rank=256), advantage=dict(max_rank=256)),
    },
    "cartpole": {
        "task": "cartpole",
        "preset": "tiny",
        "sizes": [
            dict(n_x=7, n_v=7, n_theta=21, n_omega=15, n_force=5),
            dict(n_x=9, n_v=9, n_theta=31, n_omega=21, n_force=7),
            dict(n_x=13, n_v=13, n_theta=41, n_omega=31, n_force=9),
            dict(n_x=17, n_v=17, n_theta=61, n_omega=41, n_force=11),
            dict(n_x=21, n_v=21, n_theta=81, n_omega=61, n_force=13),
        ],
        # Measured at 13x13x41x31: caps 64/160 bind (A needs rank ~210) and the solve drifts to a
        # 140 % wrong V; 128/320 with 15 advantage sweeps converges to 0.3 %.
        "solver": dict(value=dict(max_rank=128), advantage=dict(max_rank=320, max_sweeps=15)),
    },
    # The flagship: a 6-D state (one discrete axis) and 3-D action (one discrete), solved with
    # the `quick` training preset's solver. The last size is the `quick` grid itself.
    "pusher_slider": {
        "task": "pusher",
        "preset": "quick",
        "resize": "grids",  # sizes are arguments of make_grids, not preset fields
        "sizes": [
            dict(n_block=7, n_theta=8, n_px=3, n_py=3, n_vn=3, n_vt=3),
            dict(n_block=9, n_theta=12, n_px=4, n_py=5, n_vn=5, n_vt=5),
            dict(n_block=11, n_theta=12, n_px=4, n_py=5, n_vn=5, n_vt=5),
            dict(n_block=25, n_theta=24, n_px=6, n_py=9, n_vn=7, n_vt=7),
            dict(n_block=51, n_theta=48, n_px=8, n_py=17, n_vn=11, n_vt=11),
        ],
        "solver": dict(),
    },
}
QUICK_SIZES = 2


def _rss_kib(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def worker(system: str, size: int, method: str, out: str, threads: int, dense_gib: float) -> None:
    """Run one solve and write its metrics (JSON) and value grid (torch file)."""
    from dataclasses import replace

    import torch

    from ttdp.dp import DenseConfig, DenseTooLarge, dense_value_iteration, solve, table_bytes
    from ttdp.systems import get_task

    torch.set_num_threads(threads)
    spec = BENCH[system]
    task = get_task(spec["task"])
    preset = task.preset(spec["preset"])
    sizes = spec["sizes"][size]
    if spec.get("resize") == "grids":
        from ttdp.systems.pusher_slider import make_grids

        preset = replace(preset, grids=make_grids(f"bench{size}", **sizes))
    else:
        preset = replace(preset, **sizes)
    prob = task.make_problem(preset)
    cfg = preset.solver.replace(**spec["solver"])
    states = 1
    for n in prob.state_grid.shape:
        states *= n
    actions = 1
    for n in prob.action_grid.shape:
        actions *= n
    rec = {"system": system, "size": size, "method": method, "states": states,
           "actions": actions, "state_shape": list(prob.state_grid.shape),
           "action_shape": list(prob.action_grid.shape)}
    base = _rss_kib("VmRSS")
    t0 = time.perf_counter()
    if method == "dense":
        dcfg = DenseConfig(n_eval=10, tol=1e-8, memory_limit=int(dense_gib * 2**30),
                           reward_scaling=cfg.reward_scaling)
        rec["table_bytes"] = table_bytes(prob)
        try:
            sol = dense_value_iteration(prob, dcfg)
        except DenseTooLarge:
            rec["status"] = "too_large"
            Path(out + ".json").write_text(json.dumps(rec))
            return
        values = sol.values
        rec.update(iterations=sol.iterations, stop=sol.stop_reason.value)
    else:
        sol = solve(prob, cfg)
        values = sol.values_on_grid()
        h = sol.history
        rec.update(
            iterations=sol.iterations, stop=sol.stop_reason.value,
            rank_v=max(sol.V.ranks), rank_a=max(sol.A.ranks),
            cross_error_a=h[-1].cross_error_a if h else float("nan"),
            tt_bytes=8 * (sol.V.numel_cores + sol.A.numel_cores),
            evaluations=sum(sum(r.evaluations.values()) for r in h),
            phase_seconds={p: sum(r.seconds.get(p, 0.0) for r in h)
                           for p in ("policy", "value", "advantage")},
        )
    rec["seconds"] = time.perf_counter() - t0
    rec["peak_mib"] = max(0, _rss_kib("VmHWM") - base) / 1024
    rec["status"] = "ok"
    torch.save(values.to(torch.float64), out + ".pt")
    Path(out + ".json").write_text(json.dumps(rec))


def run_one(system, size, method, tmp, threads, timeout, dense_gib) -> dict:
    out = os.path.join(tmp, f"{system}_{size}_{method}")
    cmd = [sys.executable, __file__, "--worker", system, str(size), method, out,
           "--threads", str(threads), "--dense-gib", str(dense_gib)]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "seconds": time.perf_counter() - t0}
    if proc.returncode != 0 or not os.path.exists(out + ".json"):
        # -9: killed (the kernel's OOM killer, typically)
        tail = (proc.stderr or "").strip().splitlines()[-1:] or [""]
        return {"status": f"failed (rc {proc.returncode}: {tail[0][:80]})"}
    rec = json.loads(Path(out + ".json").read_text())
    rec["values"] = out + ".pt"
    return rec


def _fmt_mem(mib: float) -> str:
    return f"{mib:,.0f}" if mib >= 10 else f"{mib:.1f}"


def measure(system: str, threads: int, quick: bool, timeout: float, dense_gib: float) -> dict:
    """All sizes of one system, TT then dense (dense stops after its first failure)."""
    import torch

    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    spec = BENCH[system]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        dense_dead = False
        for k in range(QUICK_SIZES if quick else len(spec["sizes"])):
            tt = run_one(system, k, "tt", tmp, threads, timeout, dense_gib)
            if dense_dead:
                dn = {"status": "skipped"}
            else:
                dn = run_one(system, k, "dense", tmp, threads, timeout, dense_gib)
                dense_dead = dn["status"] != "ok"
            err = None
            if tt.get("status") == "ok" and dn.get("status") == "ok":
                vt = torch.load(tt.pop("values"))
                vd = torch.load(dn.pop("values"))
                err = float((vt - vd).norm() / vd.norm())
            tt.pop("values", None)
            dn.pop("values", None)
            rows.append({"size": k, "tt": tt, "dense": dn, "error": err})
            print(system, k, tt.get("status"), f"{tt.get('seconds', 0):.1f}s",
                  dn.get("status"), f"{dn.get('seconds', 0):.1f}s", err, flush=True)
    return {
        "command": f"python benchmarks/bench_solve.py --threads {threads} --systems {system}"
                   + (" --quick" if quick else ""),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "torch": torch.__version__, "machine": platform.machine(), "cores": os.cpu_count(),
        "threads": threads, "dense_gib": dense_gib, "timeout": timeout,
        "load": [load0, os.getloadavg()[0]], "seconds": time.perf_counter() - t0,
        "rows": rows,
    }


def _row(system: str, r: dict) -> str:
    tt, dn, err = r["tt"], r["dense"], r["error"]
    ref = tt if "states" in tt else dn
    shape = "x".join(map(str, ref.get("state_shape", []))) or "?"
    acts = "x".join(map(str, ref.get("action_shape", []))) or "?"
    pairs = ref.get("states", 0) * ref.get("actions", 0)
    if tt.get("status") == "ok":
        tt_cols = (f"{tt['seconds']:.1f} | {_fmt_mem(tt['peak_mib'])} | {tt['iterations']} | "
                   f"{tt['stop']} | {tt['rank_v']}/{tt['rank_a']} | "
                   f"{tt['cross_error_a']:.1e} | {tt['tt_bytes'] / 1024:,.0f} | "
                   f"{tt['evaluations']:,}")
    else:
        tt_cols = f"{tt.get('status')} (> {tt.get('seconds', 0):.0f} s) | | | | | | |"
    if dn.get("status") == "ok":
        dn_cols = (f"{dn['seconds']:.1f} | {_fmt_mem(dn['peak_mib'])} | {dn['iterations']} | "
                   f"{dn['table_bytes'] / 2**20:,.0f}")
    elif dn.get("status") == "too_large":
        dn_cols = f"too large | | | {dn['table_bytes'] / 2**20:,.0f}"
    else:
        dn_cols = f"{dn.get('status')} | | |"
    ratio = (f"{dn['seconds'] / tt['seconds']:.2f}"
             if tt.get("status") == "ok" and dn.get("status") == "ok" else "")
    e = f"{err:.2e}" if err is not None else ""
    return (f"| {system} | {shape} | {acts} | {pairs:,} | {tt_cols} | {dn_cols} | {ratio} "
            f"| {e} |")


def render(raw: dict) -> str:
    """The RESULTS.md section from the stored measurements of every system."""
    lines = [
        SECTION,
        "",
        "`python benchmarks/bench_solve.py --threads 1` (all systems; `--systems NAME` re-measures"
        " one and keeps the others' stored rows, `benchmarks/bench_solve.json`). Each solve runs "
        "alone in a fresh subprocess, float64 on the CPU; memory = peak resident size minus the "
        "size before the solve; a solve past the timeout is stopped.",
        "",
        "TT = `ttdp.dp.solve` with the system's `tiny` solver preset "
        "(eps, n_v, delta_max as in `ttdp/systems/*.py`) with "
        + ", ".join(f"{s} " + " ".join(f"{k}={v}" for k, v in BENCH[s]["solver"].items())
                    for s in BENCH if BENCH[s]["solver"])
        + "; pusher_slider with the `quick` training preset's solver "
        "(`ttdp/systems/pusher_slider/presets.py`: eps 1e-3, rank caps V/A 40/60, n_v = 2, up "
        "to 80 iterations). Dense = "
        "`dense_value_iteration` with `n_eval=10, tol=1e-8` (converged to near machine "
        "precision) on the same grid, interpolation and projection, up to a transition table "
        "of `--dense-gib` (4 GiB). Error = relative L2 distance of the TT value function to "
        "the dense one over all grid states. `ratio` = dense time / TT time (> 1: TT faster). "
        "`stop`: converged (delta <= delta_max) or max_iterations; `errA` = validation error "
        "of the last advantage cross (far above eps_a: the cross did not converge, by rank cap "
        "or sweep limit).",
        "",
        "| system | state grid | actions | states x actions | TT s | TT MiB | TT it | stop "
        "| rank V/A | errA | TT stored KiB | evals | dense s | dense MiB | dense it "
        "| table MiB | ratio | error |",
        "|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    runs = []
    for system in BENCH:
        if system not in raw:
            continue
        m = raw[system]
        lines += [_row(system, r) for r in m["rows"]]
        runs.append(f"- {system}: measured {m['date']}, torch {m['torch']}, {m['machine']} "
                    f"{m['cores']} cores, {m['threads']} thread(s), load average "
                    f"{m['load'][0]:.1f} before / {m['load'][1]:.1f} after (shared machine), "
                    f"{m['seconds']:.0f} s in all, timeout {m['timeout']:.0f} s per solve.")
    return "\n".join(lines + ["", *runs, ""])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads per solve (default 1: the shared machine has 2 cores)")
    p.add_argument("--quick", action="store_true", help=f"only the first {QUICK_SIZES} sizes")
    p.add_argument("--no-write", action="store_true", help="print only")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds per solve")
    p.add_argument("--dense-gib", type=float, default=4.0,
                   help="memory limit of the dense transition table [GiB]")
    p.add_argument("--systems", nargs="+", choices=list(BENCH), default=list(BENCH),
                   help="systems to measure (default all); the others keep their stored rows")
    p.add_argument("--render", action="store_true",
                   help="measure nothing: rewrite the section from the stored rows")
    p.add_argument("--worker", nargs=4, metavar=("SYSTEM", "SIZE", "METHOD", "OUT"),
                   help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        system, size, method, out = a.worker
        worker(system, int(size), method, out, a.threads, a.dense_gib)
        return
    raw = json.loads(RAW.read_text()) if RAW.exists() else {}
    for system in [] if a.render else a.systems:
        raw[system] = measure(system, a.threads, a.quick, a.timeout, a.dense_gib)
        if not a.no_write:  # store after each system: a long run keeps what it measured
            atomic_write_text(json.dumps(raw, indent=1) + "\n", RAW)
    text = render(raw)
    print(text)
    if not a.no_write:
        write_section(SECTION, text)


if __name__ == "__main__":
    main()
