"""TTGO benchmark: argmax over the action axes of a TT shaped like the pushing advantage.

TT axes: 6 state axes (s_x, s_y 200, s_theta 200 periodic, p_x 20, p_y 50, face 4 discrete)
then 3 action axes (v_n 50, v_t 50, next face 4 discrete); interior ranks 10, 30, 60; random
but smooth cores (a few low cosine/Fourier modes per continuous axis). Measures, in one run:
latency for ONE state, throughput for batches of 1,000 / 10,000 / 100,000 states, and the
optimality gap against brute force over all 10,000 action combinations, for TTGO and for
brute force (every action combination per state, vectorized: one GEMM of the left vectors
with the precomputed (r, 10000) action matrix, i.e. ``ttdp.optim.EXACT``).

Usage: ``python benchmarks/bench_ttgo.py [--threads 1] [--quick] [--no-write]``. Writes the
``## TTGO`` section of benchmarks/RESULTS.md (only that section).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

import torch
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.optim import EXACT, SOLVER, TTGOConfig, argmax, condition, global_max, global_min, prepare
from ttdp.tt import TT, Axis, Grid, eval_indices

SECTION = "## TTGO"


def pushing_grid() -> Grid:
    return Grid.of(
        Axis.uniform(-0.5, 0.5, 200, name="s_x"),
        Axis.uniform(-0.5, 0.5, 200, name="s_y"),
        Axis.uniform(-math.pi, math.pi, 200, periodic=True, name="s_theta"),
        Axis.uniform(-0.1, -0.065, 20, name="p_x"),
        Axis.uniform(-0.06, 0.06, 50, name="p_y"),
        Axis.discrete([0, 1, 2, 3], name="face"),
        Axis.uniform(0.0, 0.1, 50, name="v_n"),
        Axis.uniform(-0.1, 0.1, 50, name="v_t"),
        Axis.discrete([0, 1, 2, 3], name="next_face"),
    )


def smooth_core(r0: int, ax: Axis, r1: int, g: torch.Generator, modes: int = 5) -> torch.Tensor:
    """Random core whose slices vary smoothly along a continuous axis (iid on discrete ones)."""
    n = ax.n
    if ax.is_discrete:
        core = torch.randn(r0, n, r1, generator=g, dtype=torch.float64)
    else:
        t = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
        if ax.periodic:
            t = torch.arange(n, dtype=torch.float64) / n
            basis = [torch.ones(n, dtype=torch.float64)]
            for f in range(1, modes):
                arg = 2 * math.pi * f * t
                basis += [torch.cos(arg) / f**2, torch.sin(arg) / f**2]
        else:
            basis = [torch.cos(math.pi * f * t) / (1 + f) ** 2 for f in range(modes)]
        phi = torch.stack(basis)
        coef = torch.randn(r0, phi.shape[0], r1, generator=g, dtype=torch.float64)
        core = torch.einsum("afb,fn->anb", coef, phi)
    # typical |v @ slice| ~ |v| for unit v, so values stay O(1) along the train
    return core * math.sqrt(r0 / (core**2).sum(dim=(0, 2)).mean())


def make_tt(rank: int, seed: int = 0) -> TT:
    grid = pushing_grid()
    g = torch.Generator().manual_seed(seed)
    ranks = [1] + [rank] * (grid.d - 1) + [1]
    return TT([smooth_core(ranks[i], grid.axes[i], ranks[i + 1], g) for i in range(grid.d)], grid)


def add_constant(tt: TT, c: float) -> TT:
    """``tt + c`` as a TT of rank + 1 (block cores), to mimic a mostly negative advantage."""
    cores = []
    for i, g in enumerate(tt.cores):
        r0, n, r1 = g.shape
        ones = torch.ones(1, n, 1, dtype=g.dtype)
        if i == 0:
            cores.append(torch.cat([g, c * ones], dim=2))
        elif i == tt.d - 1:
            cores.append(torch.cat([g, ones], dim=0))
        else:
            z = torch.zeros(r0 + 1, n, r1 + 1, dtype=g.dtype)
            z[:r0, :, :r1], z[r0:, :, r1:] = g, 1.0
            cores.append(z)
    return TT(cores, tt.grid)


def random_states(n: int, g: torch.Generator) -> torch.Tensor:
    grid = pushing_grid()
    cols = []
    for a in grid.axes[:6]:
        if a.is_discrete:
            cols.append(torch.randint(0, a.n, (n,), generator=g).to(torch.float64))
        else:
            cols.append(a.lo + (a.hi - a.lo) * torch.rand(n, generator=g, dtype=torch.float64))
    return torch.stack(cols, dim=1)


def action_matrix(tt: TT) -> torch.Tensor:
    """``(r_6, 10000)`` products of the action cores (independent of ttdp.optim's search)."""
    a, b, c = tt.cores[6:]
    return torch.einsum("aib,bjc,ck->aijk", a, b, c[:, :, 0]).reshape(a.shape[0], -1)


def timed(fn, reps: int) -> float:
    """Median seconds of ``reps`` calls after two warm-up calls."""
    fn(), fn()
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def gap_stats(values: torch.Tensor, best: torch.Tensor, mean: torch.Tensor) -> dict:
    gap = best - values
    rel = gap / (best - mean)
    return {
        "mean_rel": float(rel.mean()),
        "max_rel": float(rel.max()),
        "mean_abs": float(gap.mean()),
        "exact": float((gap <= 1e-12 * (1 + best.abs())).double().mean()),
    }


CONFIGS = {
    "beam k=10 (default)": TTGOConfig(),
    "beam k=3": TTGOConfig(k=3),
    "beam k=30": TTGOConfig(k=30),
    "beam k=10, no diversity": TTGOConfig(diverse=False),
    "beam k=10, square": TTGOConfig(transform="square"),
    "beam k=10, shift (mean)": TTGOConfig(transform="shift"),
    "beam k=10, bound": TTGOConfig(transform="bound"),
    "beam k=10, exact scores (score_tol 0)": TTGOConfig(score_tol=0.0),
    "beam k=10, refine 1 (SOLVER)": TTGOConfig(refine=1),
    "beam k=10, refine 1, window +-3": TTGOConfig(refine=1, refine_window=3),
    "beam k=10, tail 4 (2 beam axes)": TTGOConfig(tail=4),
    "sample k=10, alpha 1": TTGOConfig(method="sample"),
    "sample k=10, alpha 4": TTGOConfig(method="sample", alpha=4.0),
}


def run(threads: list[int], quick: bool) -> str:
    torch.set_num_threads(threads[0])
    ranks = (10, 30) if quick else (10, 30, 60)
    batches = (1000, 10000) if quick else (1000, 10000, 100000)
    n_gap = 2000
    load0 = os.getloadavg()
    lines_lat, lines_thr, lines_gap, lines_cfg = [], [], [], []
    g = torch.Generator().manual_seed(123)
    x_gap = random_states(n_gap, g)
    x_big = random_states(max(batches), g)
    t_start = time.perf_counter()
    for rank in ranks:
        tt = make_tt(rank)
        ttgo = prepare(tt, 6, TTGOConfig())
        brute = prepare(tt, 6, EXACT)
        solver = prepare(tt, 6, SOLVER)
        # brute force reference, checked against an independent contraction
        ref = argmax(brute, x_gap)
        w = action_matrix(tt)
        left = condition(tt, x_gap).left
        full = left @ w
        assert torch.allclose(ref.values, full.max(dim=1).values, atol=1e-12)
        best, mean = full.max(dim=1).values, full.mean(dim=1)
        one = x_big[:1]
        for th in threads:
            torch.set_num_threads(th)
            # latency, one state (median of 300 calls)
            lat_t = timed(lambda: argmax(ttgo, one), 300)  # noqa: B023
            lat_b = timed(lambda: argmax(brute, one), 300)  # noqa: B023
            lat_s = timed(lambda: argmax(solver, one), 300)  # noqa: B023
            lines_lat.append(
                f"| {rank} | {th} | {lat_t * 1e6:.0f} | {lat_s * 1e6:.0f} | {lat_b * 1e6:.0f} | "
                f"{lat_b / lat_t:.2f} |"
            )
            for nb in batches:
                xb = x_big[:nb]
                reps = 3 if nb <= 10000 else 1
                tt_s = timed(lambda: argmax(ttgo, xb), reps)  # noqa: B023
                so_s = timed(lambda: argmax(solver, xb), reps)  # noqa: B023
                br_s = timed(lambda: argmax(brute, xb), reps)  # noqa: B023
                lines_thr.append(
                    f"| {rank} | {th} | {nb} | {nb / tt_s:,.0f} | {nb / so_s:,.0f} | "
                    f"{nb / br_s:,.0f} | {br_s / tt_s:.2f} | {br_s / so_s:.2f} |"
                )
        torch.set_num_threads(threads[0])
        st = gap_stats(argmax(ttgo, x_gap).values, best, mean)
        lines_gap.append(
            f"| {rank} | {st['mean_rel']:.2e} | {st['max_rel']:.3f} | {st['mean_abs']:.2e} | "
            f"{st['exact']:.3f} | {float((best - mean).mean()):.3f} |"
        )
        for name, cfg in CONFIGS.items():
            prep = prepare(tt, 6, cfg)
            st = gap_stats(argmax(prep, x_gap).values, best, mean)
            xs = x_big[:10000]
            sec = timed(lambda: argmax(prep, xs), 3)  # noqa: B023
            lines_cfg.append(
                f"| {rank} | {name} | {st['mean_rel']:.2e} | {st['max_rel']:.3f} | "
                f"{st['exact']:.3f} | {10000 / sec:,.0f} |"
            )
    # advantage-like offset: F - 3 std (mostly negative); shift transforms are offset-invariant
    tt = make_tt(30)
    w = action_matrix(tt)
    full = condition(tt, x_gap).left @ w
    shifted = add_constant(tt, -3.0 * float(full.std()))
    fs = full - 3.0 * float(full.std())
    best, mean = fs.max(dim=1).values, fs.mean(dim=1)
    lines_off = []
    for name, cfg in [
        ("shift_square (default)", TTGOConfig()),
        ("square", TTGOConfig(transform="square")),
        ("shift", TTGOConfig(transform="shift")),
        ("bound", TTGOConfig(transform="bound")),
    ]:
        st = gap_stats(argmax(prepare(shifted, 6, cfg), x_gap).values, best, mean)
        lines_off.append(
            f"| {name} | {st['mean_rel']:.2e} | {st['max_rel']:.3f} | {st['exact']:.3f} |"
        )
    # unconditioned global max/min of the whole TT (a heuristic at this size) vs random entries
    lines_glob = []
    for rank in ranks:
        tt = make_tt(rank)
        t0 = time.perf_counter()
        hi = global_max(tt)
        t_hi = time.perf_counter() - t0
        lo = global_min(tt)
        sample = eval_indices(tt, tt.grid.random_indices(200000, torch.Generator().manual_seed(5)))
        lines_glob.append(
            f"| {rank} | {float(hi.value):.4f} | {float(sample.max()):.4f} | "
            f"{float(lo.value):.4f} | {float(sample.min()):.4f} | {t_hi:.2f} |"
        )
    total = time.perf_counter() - t_start
    load1 = os.getloadavg()
    head = [
        SECTION,
        "",
        f"`python benchmarks/bench_ttgo.py --threads {','.join(map(str, threads))}"
        f"{' --quick' if quick else ''}`: torch {torch.__version__}, float64, CPU "
        f"({platform.processor() or platform.machine()}, {os.cpu_count()} cores), "
        f"load average {load0[0]:.1f} before / {load1[0]:.1f} after (the machine is shared; "
        f"timings are medians), {total:.0f} s in all.",
        "",
        "TT: states 200/200/200(periodic)/20/50/4(discrete), actions 50/50/4(discrete) = 10,000 "
        "combinations, interior ranks r, smooth random cores. TTGO = `prepare(tt, 6)` with the "
        "default `TTGOConfig()` (beam k = 10 over v_n, shifted-square scores, local maxima first, "
        "then the 200 (v_t, face) completions of each beam checked exactly). Brute force = "
        "`prepare(tt, 6, EXACT)`: all 10,000 actions per state in one GEMM with the precomputed "
        "(r, 10000) action matrix (its values are asserted equal to an independent contraction).",
        "",
        "Latency for ONE state (median of 300 calls; us). TTGO = `POLICY` (default), "
        "TTGO + refine = `SOLVER` (one refinement sweep):",
        "",
        "| rank | threads | TTGO | TTGO + refine | brute force | brute / TTGO |",
        "|---:|---:|---:|---:|---:|---:|",
        *lines_lat,
        "",
        "Throughput (states/s; ratio = brute-force time / TTGO time, > 1: TTGO faster):",
        "",
        "| rank | threads | batch | TTGO | TTGO + refine | brute force | ratio | ratio (refine) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
        *lines_thr,
        "",
        f"Optimality gap of the default TTGO against brute force ({n_gap} random states between "
        "grid nodes). Relative gap = (best - found) / (best - mean over actions):",
        "",
        "| rank | mean rel. gap | max rel. gap | mean abs. gap | fraction exact | "
        "mean (best - mean) |",
        "|---:|---:|---:|---:|---:|---:|",
        *lines_gap,
        "",
        f"Options compared (gap on the same states; throughput on 10,000 states, "
        f"{threads[0]} thread(s)):",
        "",
        "| rank | config | mean rel. gap | max rel. gap | fraction exact | states/s |",
        "|---:|---|---:|---:|---:|---:|",
        *lines_cfg,
        "",
        "Advantage-like offset (rank 30 TT minus 3 std, mostly negative; relative gap):",
        "",
        "| transform | mean rel. gap | max rel. gap | fraction exact |",
        "|---|---:|---:|---:|",
        *lines_off,
        "",
        "Unconditioned `global_max` / `global_min` (default `GLOBAL`: beam k = 512, tail 4096, "
        "4 refinement sweeps) of the whole 2e13-entry TT, against the extremes of 200,000 "
        "random entries:",
        "",
        "| rank | global max | max of random entries | global min | min of random entries | "
        "seconds (max) |",
        "|---:|---:|---:|---:|---:|---:|",
        *lines_glob,
        "",
    ]
    return "\n".join(head)




def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--threads",
        default="1",
        help="comma-separated torch thread counts to time (default 1: on the shared 2-core "
        "machine, 2 threads ran 10-100x slower whenever other jobs were running)",
    )
    p.add_argument("--quick", action="store_true", help="ranks 10/30, batches up to 10,000")
    p.add_argument("--no-write", action="store_true", help="print only")
    a = p.parse_args()
    text = run([int(t) for t in a.threads.split(",")], a.quick)
    print(text)
    if not a.no_write:
        write_section(SECTION, text)


if __name__ == "__main__":
    main()
