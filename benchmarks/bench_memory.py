"""Peak memory of ``Policy.act`` and ``eval_points`` on large inputs, against ``max_batch``.

Usage::

    python benchmarks/bench_memory.py RUN_DIR [--n 1000000] [--before SRC] [--no-write]

``RUN_DIR`` is a trained run (e.g. ``ttdp train pusher --preset tiny --out RUN_DIR``). Each
measurement runs in a fresh process: it loads the solution, builds ``n`` valid inputs (states
for ``act`` and ``V``, state-action points for ``A``), warms up on 100 of them, then calls once;
the reported number is the peak resident memory during the call minus the resident memory just
before it (MiB: the peak ``VmHWM`` is reset through ``/proc/self/clear_refs`` right before the
call, Linux only; glibc's mmap threshold is fixed at 64 KiB and freed heap trimmed first, so
the resident size follows the live tensors), next to the size of the input.
``--before SRC`` also measures the library found at ``SRC`` (a checkout of an older commit,
put first on ``sys.path``) in the same run, so the two sets of numbers share the machine load.
Writes the ``## Memory`` section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

SECTION = "## Memory"

_CHILD = r"""
import json, sys, time
import torch
torch.set_num_threads(1)
from ttdp.runs import load_policy
from ttdp.tt import eval_points

run, what, n, mb = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
policy, info = load_policy(run)
sol = policy.solution
if what == "act" and mb > 0:
    try:
        from ttdp.dp import Policy
        policy = Policy(sol, project=policy.project, max_batch=mb)
    except TypeError:  # a version without Policy(max_batch=)
        mb = -1
g = torch.Generator().manual_seed(0)
sg, ag = sol.state_grid, sol.action_grid

def sample(grid, n):
    cols = []
    for a in grid.axes:
        if a.is_discrete:
            idx = torch.randint(0, a.n, (n,), generator=g)
            cols.append(torch.tensor(a.nodes, dtype=torch.float64)[idx])
        else:
            cols.append(a.lo + (a.hi - a.lo) * torch.rand(n, generator=g, dtype=torch.float64))
    return torch.stack(cols, 1)

if what == "act":
    x = sample(sg, n)
    fn = lambda z: policy.act(z)
elif what == "V":
    x = sample(sg, n)[:, list(sol.state_order)]
    fn = lambda z: eval_points(sol.V, z, max_batch=mb)
else:
    s, a = sample(sg, n), sample(ag, n)
    x = torch.cat([s[:, list(sol.state_order)], a[:, list(sol.action_order)]], 1)
    fn = lambda z: eval_points(sol.A, z, max_batch=mb)
fn(x[:100])

def status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024

# Give freed heap back to the system, then reset the peak (VmHWM) to the current RSS: the
# input's construction must not count, and new allocations must not hide in freed memory.
import ctypes
ctypes.CDLL("libc.so.6").malloc_trim(0)
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")
before = status("VmRSS")
t0 = time.perf_counter()
out = fn(x)
secs = time.perf_counter() - t0
peak = status("VmHWM")
print(json.dumps({"what": what, "n": n, "max_batch": mb, "input_MiB": x.numel() * 8 / 2**20,
                  "output_MiB": out.numel() * out.element_size() / 2**20,
                  "peak_minus_before_MiB": peak - before, "seconds": secs}))
"""


def _measure(src: str | None, run: str, what: str, n: int, mb: int) -> dict:
    # A fixed mmap threshold: every large tensor is its own mapping, returned to the system
    # when freed, so the resident size follows the live tensors (glibc raises it otherwise).
    env = dict(os.environ, OMP_NUM_THREADS="1", MALLOC_MMAP_THRESHOLD_="65536")
    if src is not None:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run([sys.executable, "-c", _CHILD, run, what, str(n), str(mb)],
                       capture_output=True, text=True, env=env, cwd=src or None)
    if p.returncode != 0:
        raise RuntimeError(f"{what} n={n} max_batch={mb}: {p.stderr.strip().splitlines()[-1]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--max-batch", type=int, nargs="+", default=[2**12, 2**14, 2**16])
    ap.add_argument("--before", default=None, help="source tree of the version to compare with")
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    rows = []
    for what in ("act", "V", "A"):
        for mb in a.max_batch:
            r = _measure(None, a.run, what, a.n, mb)
            r["version"] = "this"
            rows.append(r)
            print(json.dumps(r), flush=True)
        if a.before:
            r = _measure(a.before, a.run, what, a.n, a.max_batch[-1])
            r["version"] = "before"
            rows.append(r)
            print(json.dumps(r), flush=True)
    load1 = os.getloadavg()[0]
    import torch

    lines = [
        f"`python benchmarks/bench_memory.py RUN_DIR --n {a.n}"
        + (" --before SRC" if a.before else "") + "`: RUN_DIR a `tiny` run (ranks of that run: "
        "tiny, so the numbers are dominated by the per-point arrays, not the TT), "
        f"torch {torch.__version__}, float64, {platform.machine()} CPU, 1 thread, load average "
        f"{load0:.1f} before / {load1:.1f} after (shared machine), "
        f"{time.perf_counter() - t_start:.0f} s in all. Peak resident memory during one call "
        "minus the resident memory just before it (MiB); every measurement in a fresh process. "
        "`before` = the library before this change (no chunking of the point arrays; "
        "`Policy.act` had no `max_batch`).",
        "",
        "| call | version | n | max_batch | input (MiB) | output (MiB) | peak - before (MiB) "
        "| (peak - before - output) / max_batch (bytes) | seconds |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    names = {"act": "`Policy.act`", "V": "`eval_points(V)`", "A": "`eval_points(A)`"}
    for r in rows:
        mb = "none" if r["max_batch"] < 0 else f"{r['max_batch']:,}"
        extra = r["peak_minus_before_MiB"] - r["output_MiB"]
        per = "" if r["version"] == "before" else f"{max(extra, 0) * 2**20 / r['max_batch']:.0f}"
        lines.append(
            f"| {names[r['what']]} | {r['version']} | {r['n']:,} | {mb} | {r['input_MiB']:.0f} "
            f"| {r['output_MiB']:.0f} | {r['peak_minus_before_MiB']:.0f} | {per} "
            f"| {r['seconds']:.1f} |"
        )
    lines += [
        "",
        "Bound (this version): the working memory beyond the result is O(max_batch), not "
        "O(n): about the bytes per row of a `max_batch` chunk given above (`Policy.act`: the "
        "TTGO search; `eval_points`: index, weight and interpolation arrays); inputs are "
        "validated in blocks of 2^14-2^16 rows. Lower `max_batch` (`Policy(..., "
        "max_batch=)`, `eval_points(..., max_batch=)`, `SolverConfig.max_batch`) to lower it. "
        "`seconds` is one call under the stated load, not a speed comparison.",
    ]
    text = "\n".join(lines)
    print(text)
    if not a.no_write:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from _results import write_section

        write_section(SECTION, text)


if __name__ == "__main__":
    main()
