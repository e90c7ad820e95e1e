"""Evaluations per second of the MuJoCo transition function through each executor.

In-process, a local process pool and Ray, with 1 and 2 workers, on the same batch of pushing
states and actions; also the per-batch overhead of each executor, measured with the (cheap)
quasi-static step. Results are checked to be identical to the in-process run. Writes the
``## Executors`` section of ``benchmarks/RESULTS.md``::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_executors.py [--points 2000]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from functools import partial
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import write_section  # noqa: E402

from ttdp.dp.executors import DistributedStep, InProcessExecutor, PoolExecutor  # noqa: E402
from ttdp.sim.mujoco_step import MujocoStep  # noqa: E402
from ttdp.systems.pusher_slider import PAPER, step  # noqa: E402


def batch(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Random pushing states (half touching) and actions, float64."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, 8, generator=g, dtype=torch.float64)
    p = PAPER
    px = torch.where(u[:, 3] < 0.5, torch.full_like(u[:, 3], p.x_touch),
                     p.p_x_min + (p.x_touch - p.p_x_min) * u[:, 3])  # fmt: skip
    x = torch.stack([u[:, 0] - 0.5, u[:, 1] - 0.5, (u[:, 2] - 0.5) * 6.28, px,
                     (u[:, 4] - 0.5) * 0.12, torch.randint(0, 4, (n,), generator=g).double()],
                    dim=1)  # fmt: skip
    a = torch.stack([u[:, 5] * 0.1, (u[:, 6] - 0.5) * 0.2,
                     torch.randint(0, 4, (n,), generator=g).double()], dim=1)  # fmt: skip
    return x, a


def _time(fn, s, a, repeats: int) -> tuple[float, torch.Tensor]:
    out = fn(s, a)  # warm-up: starts workers, builds the simulator there
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(s, a)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    s, a = batch(args.points)
    s_cheap, a_cheap = batch(20 * args.points, seed=1)
    mj, cheap = MujocoStep(PAPER), partial(step, params=PAPER, validate=False)
    makers = [("in-process", 1, InProcessExecutor), ("process pool", 1, lambda: PoolExecutor(1)),
              ("process pool", 2, lambda: PoolExecutor(2))]  # fmt: skip
    try:
        from ttdp.dp.executors import RayExecutor

        makers += [("ray", 1, lambda: RayExecutor(1)), ("ray", 2, lambda: RayExecutor(2))]
    except ModuleNotFoundError:  # pragma: no cover
        pass
    rows, ref, ref_cheap = [], None, None
    for name, w, make in makers:
        if name == "ray":
            import ray

            if ray.is_initialized():
                ray.shutdown()
        ex = make()
        try:
            t_mj, out = _time(DistributedStep(mj, ex), s, a, args.repeats)
            t_ch, out_ch = _time(DistributedStep(cheap, ex), s_cheap, a_cheap, args.repeats)
        finally:
            ex.close()
        if ref is None:
            ref, ref_cheap, t_ref = out, out_ch, t_mj
        same = bool(torch.equal(out, ref) and torch.equal(out_ch, ref_cheap))
        rows.append((name, w, args.points / t_mj, t_ref / t_mj, t_ch, same))
        print(f"{name:13s} {w}  {args.points / t_mj:8.0f} MuJoCo evals/s  speed-up "
              f"{t_ref / t_mj:4.2f}  cheap batch {1e3 * t_ch:7.1f} ms  identical {same}",
              flush=True)  # fmt: skip
    load = os.getloadavg()[0]
    lines = [
        "MuJoCo one-step transitions (`ttdp.sim.mujoco_step.MujocoStep`: block at rest, one "
        f"0.025 s control step of 13 physics steps) on {args.points} random pushing states "
        "and actions, through each executor of `ttdp.dp.executors` (one batch split evenly "
        f"over the workers, best of {args.repeats} after a warm-up). The overhead column is "
        f"the time of a batch of {20 * args.points} quasi-static steps (which cost ~nothing "
        "in-process): pickling, transfer and gather. `identical`: every output equals the "
        "in-process run bit for bit.",
        "",
        f"Machine: 2 cores shared with other jobs, load average {load:.1f} during the run: "
        "absolute rates are pessimistic and the 2-worker speed-up is bounded by the cores "
        "that were free.",
        "",
        "| executor | workers | MuJoCo evaluations/s | vs in-process | overhead batch (ms) | "
        "identical |",
        "|---|---|---|---|---|---|",
    ]
    for name, w, rate, sp, t_ch, same in rows:
        lines.append(f"| {name} | {w} | {rate:.0f} | {sp:.2f} | {1e3 * t_ch:.1f} | {same} |")
    lines += ["", "Command: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_executors.py "
              f"--points {args.points}`."]  # fmt: skip
    if not args.no_write:
        write_section("## Executors", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
