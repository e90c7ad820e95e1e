"""Policy latency: the lean runtime against Policy.act (TTGO), brute force and ONNX.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/bench_policy.py RUN_DIR [--paper] [--evaluate] \
        [--paper-checkpoints FILE ...] [--threads 1] [--no-write]

``RUN_DIR`` is a trained run (the README's: ``ttdp train pusher --preset quick``). Its policy is
exported with ``ttdp export`` (file size, load time), then, in the same run, in float64 and
float32, for

- ``Policy.act``: the library policy (TTGO beam search, the solution's settings);
- brute force: ``Policy`` with :data:`ttdp.optim.EXACT` (every action, the general machinery);
- runtime: :class:`ttdp.runtime.PolicyRuntime` (exact enumeration, precomputed action side);
- ONNX: the ``ttdp export --format onnx`` model in onnxruntime (needs the ``onnx`` extra);

it times one state (median and p99 of ``--calls`` calls; 1,000 for the two ``Policy`` rows) and
batches of 1, 100, 1,000 and 100,000 states, and checks that the runtime's actions equal brute
force on 10,000 random states. It also splits the runtime's 1,000-state batch into its stages,
for the current CPU path and for the torch path it replaced (which non-CPU devices still use),
and prints the cost model's predictions (:mod:`ttdp.runtime.cost`) beside the measurements.
``--paper`` adds a policy on the ``paper`` preset's grids (200 nodes per continuous state axis,
50 x 50 x 4 actions) with rank-100 smooth random cores, since a paper policy is not trained
here: its latency is that of a real one of the same ranks, its actions are not. With
``--paper``, the checkpoints of ``paper``-preset training runs given by ``--paper-checkpoints``
(default ``runs/paper/checkpoint.pt``, the policy of ``ttdp train pusher --preset paper --out
runs/paper``, and ``runs/la4/checkpoint.pt``, an earlier paper-grid run of higher rank, both
trained on this machine; not in the repository: missing files are skipped with a message) add
the real paper-grid policies: the runtime's one-state search (full product against the exact pruned
enumeration of ``ttdp/runtime/_prune.py``, for one state repeated and for 10,000 different
states) and its actions against brute force. Every policy of the action-grid size where the
pruning is considered gets that one-state search table. ``--evaluate``
times the README's evaluation (1,000 episodes, ``--set full``) with ``Policy.act`` and with the
runtime, and with ``--paper`` that of the ``--paper-run`` directory (default ``runs/paper``;
200 episodes) with the batch search ``auto`` chose and with the full product. Writes the
``## Policy runtime`` section of ``benchmarks/RESULTS.md``. Its first table
compares the one-state path with the previous one (``_one_state_before.py``) in the same run;
``--one-state-only`` runs that table alone into ``## Policy runtime: one state, own core``,
meant for ``taskset -c 1 chrt -f 1 python benchmarks/bench_policy.py ... --one-state-only``
(a real-time scheduler on one pinned CPU: on the shared machine the p99 of a plain run is the
other processes' time slices, about 4 ms).

NumPy's BLAS (OpenBLAS) reads its thread count when it is imported, so the script sets
``OPENBLAS_NUM_THREADS`` to ``--threads`` before importing it (unless already set).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

if "--threads" in sys.argv[:-1]:  # before NumPy's BLAS starts its threads
    os.environ.setdefault("OPENBLAS_NUM_THREADS", sys.argv[sys.argv.index("--threads") + 1])
else:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.deploy import export_run, load_runtime  # noqa: E402
from ttdp.dp import Policy, Solution, SolverConfig  # noqa: E402
from ttdp.optim import EXACT  # noqa: E402
from ttdp.runs import load_policy  # noqa: E402
from ttdp.runtime import PolicyRuntime, export_onnx  # noqa: E402
from ttdp.runtime._prune import PRUNE_MIN  # noqa: E402
from ttdp.systems.pusher_slider import (  # noqa: E402
    PAPER,
    PAPER_GRID,
    evaluate_policy,
    project,
    projection_spec,
)
from ttdp.tt import TT  # noqa: E402

SECTION = "## Policy runtime"
SECTION_ONE = "## Policy runtime: one state, own core"
BATCHES = (1, 100, 1000, 100_000)
ONNX_CHUNK = 10_000


def states(n: int, seed: int) -> torch.Tensor:
    """Random pusher states over the domain (faces 0..3), float64."""
    g = torch.Generator().manual_seed(seed)
    lo = torch.tensor([-0.5, -0.5, -math.pi, -0.1, -0.06, 0.0], dtype=torch.float64)
    hi = torch.tensor([0.5, 0.5, math.pi, -0.065, 0.06, 3.0], dtype=torch.float64)
    x = lo + (hi - lo) * torch.rand(n, 6, generator=g, dtype=torch.float64)
    x[:, 5] = x[:, 5].round()
    return x


def per_call(f, n: int) -> tuple[float, float]:
    """Median and p99 seconds of ``n`` calls (after 20 warm-up calls)."""
    for _ in range(min(20, n)):
        f()
    ts = np.empty(n)
    for i in range(n):
        t = time.perf_counter()
        f()
        ts[i] = time.perf_counter() - t
    return float(np.median(ts)), float(np.percentile(ts, 99))


def best_of(f, reps: int) -> float:
    f()
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return min(out)


def paper_solution(rank: int = 100, seed: int = 0) -> Solution:
    """A Solution on the paper grids whose advantage TT has smooth random rank-``rank`` cores."""
    from bench_ttgo import smooth_core  # noqa: E402  (benchmarks/ is on sys.path)

    g = torch.Generator().manual_seed(seed)
    grid = PAPER_GRID.joint
    ranks = [1] + [rank] * (grid.d - 1) + [1]
    ranks[-2] = min(rank, 4)  # the last (face) axis has 4 nodes
    cores = [smooth_core(ranks[i], grid.axes[i], ranks[i + 1], g) for i in range(grid.d)]
    sg, ag = PAPER_GRID.state, PAPER_GRID.action
    v = TT([torch.ones(1, n, 1, dtype=torch.float64) for n in sg.shape], sg)
    problem = {"name": "pusher_slider (synthetic paper-size TT)", "state_grid": sg.to_dict(),
               "action_grid": ag.to_dict(), "state_order": list(range(6)),
               "action_order": list(range(3))}
    return Solution(V=v, A=TT(cores, grid), problem=problem, fingerprint="synthetic",
                    config=SolverConfig())


def onnx_session(rt: PolicyRuntime, dtype: torch.dtype, folder: Path):
    try:
        import onnxruntime as ort
    except ImportError:
        return None, None
    f = folder / f"p_{str(dtype)[6:]}.onnx"
    size = export_onnx(rt, f, dtype=dtype)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(f), opts, providers=["CPUExecutionProvider"])
    return sess, size


def onnx_act(sess, x: torch.Tensor) -> np.ndarray:
    """Run the ONNX model on chunks of at most ONNX_CHUNK states (its intermediates are
    ``(N, r, 2 r')`` or ``(N, n, r)`` arrays: 100,000 states at once need gigabytes)."""
    xn = x.numpy()
    if xn.shape[0] <= ONNX_CHUNK:
        return sess.run(None, {"states": xn})[0]
    return np.concatenate([sess.run(None, {"states": xn[s : s + ONNX_CHUNK]})[0]
                           for s in range(0, xn.shape[0], ONNX_CHUNK)])


STAGES = ("validate + project", "locate", "leading-axes table", "other state cores",
          "action side + argmax", "action table", "total (act)")


def _stages_after(rt: PolicyRuntime, x: torch.Tensor, t: dict) -> None:
    from ttdp.runtime._cpu import _groups

    def tick(name: str, t0: float) -> float:
        t1 = time.perf_counter()
        t.setdefault(name, []).append(t1 - t0)
        return t1

    t0 = time.perf_counter()
    rt.act(x)
    t0 = tick("total (act)", t0)
    plan, xn = rt._cpu_input(x)
    t0 = tick("validate + project", t0)
    i0, w = zip(*(loc.locate(xn[:, j]) for j, loc in enumerate(plan.locators)), strict=True)
    t0 = tick("locate", t0)
    v = plan._leading(list(i0), list(w))
    t0 = tick("leading-axes table", t0)
    rows = np.arange(x.shape[0])
    for j, slices in plan.stages:
        key = i0[j][rows]
        order = np.argsort(key.astype(np.int16), kind="stable")
        rows, v = rows[order], v[order]
        v = plan._core(v, slices, key[order], None if w[j] is None else w[j][rows])
    t0 = tick("other state cores", t0)
    groups = [(None, x.shape[0])]
    if plan.merged:
        key = i0[-1][rows]
        order = np.argsort(key.astype(np.int16), kind="stable")
        rows, v = rows[order], v[order]
        groups = _groups(key[order])
    best = plan._final(np.ascontiguousarray(v), groups, False)
    t0 = tick("action side + argmax", t0)
    plan.table[best]
    tick("action table", t0)


def _stages_before(rt: PolicyRuntime, x: torch.Tensor, t: dict) -> None:
    from ttdp.runtime.projection import project_batch

    def tick(name: str, t0: float) -> float:
        t1 = time.perf_counter()
        t.setdefault(name, []).append(t1 - t0)
        return t1

    t00 = t0 = time.perf_counter()
    rt.state_grid.check_discrete("states", x)
    xp = project_batch(rt.projection, x)[:, list(rt.state_order)]
    t0 = tick("validate + project", t0)
    tab = rt._tables(x.device, x.dtype)
    i0, _, w = tab.grid.locate(xp, "clamp")
    w = w.to(x.dtype)
    t0 = tick("locate", t0)
    v = tab._leading(i0, w)
    t0 = tick("leading-axes table", t0)
    for j, c in enumerate(tab.rest, start=tab.n_left):
        v = tab._core(v, c, i0[:, j], None if c.nxt is None else w[:, j])
    t0 = tick("other state cores", t0)
    idx = torch.from_numpy((v @ tab.matrix).numpy().argmax(1))
    t0 = tick("action side + argmax", t0)
    tab.table[idx]
    tick("action table", t0)
    t["total (act)"].append(time.perf_counter() - t00)


def stage_rows(rt: PolicyRuntime, x: torch.Tensor, reps: int = 30) -> list[str]:
    """Per-stage seconds (best of ``reps``) of 1,000 states: before / after, both dtypes."""
    cols = []
    for dtype in (torch.float64, torch.float32):
        xd = x[:1000].to(dtype)
        for f in (_stages_before, _stages_after):
            t: dict = {"total (act)": []}
            for _ in range(reps):
                f(rt, xd, t)
            cols.append({k: min(v) for k, v in t.items()})
    out = ["| stage (1,000 states) | before, float64 (ms) | now, float64 (ms) | "
           "before, float32 (ms) | now, float32 (ms) |", "|---|---:|---:|---:|---:|"]
    for name in STAGES:
        out.append(f"| {name} | " + " | ".join(f"{1e3 * c.get(name, 0.0):.3f}" for c in cols)
                   + " |")
    sums = [sum(v for k, v in c.items() if k != "total (act)") for c in cols]
    out.append("| sum of the stages | " + " | ".join(f"{1e3 * v:.3f}" for v in sums) + " |")
    return out


def search_rows(sol: Solution, params, calls: int) -> list[str]:
    """One-state latency of the runtime with the full product and with the exact pruned
    search, float64 and float32: one state repeated (as the main table) and ``calls``
    different random states in turn (each call's slices and candidates are new)."""
    proj = projection_spec(params)
    x = states(calls, seed=1)  # row 0: the main table's one state
    rts = {m: PolicyRuntime.from_solution(sol, projection=proj, search=m)
           for m in ("auto", "full", "pruned")}
    out = ["| dtype | one-state search | chosen by `auto` | one state repeated, median (us) | "
           f"p99 (us) | {calls:,} different states, median (us) | p99 (us) | mean (us) | "
           f"actions as full ({calls:,} states) |",
           "|---|---|---|---:|---:|---:|---:|---:|---|"]
    notes = []
    for dtype in (torch.float64, torch.float32):
        xd = x.to(dtype)
        rows = [xd[i].numpy() for i in range(calls)]
        plan = rts["auto"].search_plan(dtype)
        notes.append(f"{str(dtype)[6:]}: `auto` chose **{plan['search']}** ({plan['reason']}"
                     + (f"; basis rank {plan['basis_rank']}, {plan['blocks']} blocks of "
                        f"{plan['block_size']}, on the sample states {plan['mean_kept_blocks']:.0f}"
                        f" blocks kept and {plan['mean_candidates']:.0f} actions scored exactly"
                        if "basis_rank" in plan else "") + ")")
        acts = {}
        for m in ("full", "pruned"):
            rt = rts[m]
            acts[m] = np.stack([rt.act(r) for r in rows])
            med, p99 = per_call(lambda rt=rt, o=rows[0]: rt.act(o), calls)
            ts = np.empty(calls)
            for i in range(calls):
                t0 = time.perf_counter()
                rt.act(rows[i])
                ts[i] = time.perf_counter() - t0
            same = ("—" if m == "full" else
                    _agreement(rts["full"], xd.double(), acts["full"], acts[m]))
            out.append(f"| {str(dtype)[6:]} | {m} | {'yes' if plan['search'] == m else ''} | "
                       f"{1e6 * med:.1f} | {1e6 * p99:.1f} | {1e6 * np.median(ts):.1f} | "
                       f"{1e6 * np.percentile(ts, 99):.1f} | {1e6 * ts.mean():.1f} | {same} |")
            print(f"  search {dtype} {m}: done", file=sys.stderr, flush=True)
    return out + ["", "; ".join(notes) + "."]


def _agreement(full: PolicyRuntime, x: torch.Tensor, a: np.ndarray, b: np.ndarray) -> str:
    """"all equal", or how many states differ and the largest float64 score gap between the
    two actions there, relative to the state's largest |score| (float32 round-off: ~1e-6)."""
    diff = np.flatnonzero((a != b).any(1))
    if len(diff) == 0:
        return "all equal"
    table = full.action_table.numpy().astype(a.dtype)
    pos = {tuple(row): i for i, row in enumerate(table.tolist())}
    s = full.scores(x[torch.from_numpy(diff)]).numpy()
    ia = np.array([pos[tuple(r)] for r in a[diff].tolist()])
    ib = np.array([pos[tuple(r)] for r in b[diff].tolist()])
    rows = np.arange(len(diff))
    gap = np.abs(s[rows, ia] - s[rows, ib]) / np.abs(s).max(1)
    return f"{len(diff)} differ, score gap <= {gap.max():.1e}"


def one_state_rows(name: str, rt: PolicyRuntime, calls: int, blocks: int = 10) -> list[str]:
    """One-state latency of the previous one-state path (``_one_state_before.py``) and the
    current one, float64 and float32: one state repeated (the main table's) and ``calls``
    different random states in turn; each cell ``calls`` calls, the two versions interleaved
    in ``blocks`` blocks so that both see the same load. Also checks that both give the same
    actions on those states."""
    from _one_state_before import before_act, before_path

    x = states(calls, seed=1)
    out = []
    for dtype in (torch.float64, torch.float32):
        rows = [r for r in x.to(dtype).numpy()]
        old = before_path(rt, dtype)
        fns = {"before": lambda s, old=old: before_act(rt, old, s), "now": rt.act}
        same = all(np.array_equal(fns["before"](r), fns["now"](r)) for r in rows[:2000])
        cells = {}
        for mode in ("repeated", "different"):
            args = [rows[0]] * calls if mode == "repeated" else rows
            ts = {k: [] for k in fns}
            step = calls // blocks
            for b in range(blocks):
                chunk = args[b * step : (b + 1) * step]
                order = ("before", "now") if b % 2 == 0 else ("now", "before")
                for k in order:
                    f = fns[k]
                    for a in chunk[:20]:
                        f(a)
                    t = np.empty(len(chunk))
                    for i, a in enumerate(chunk):
                        t0 = time.perf_counter()
                        f(a)
                        t[i] = time.perf_counter() - t0
                    ts[k].append(t)
            for k in fns:
                t = np.concatenate(ts[k])
                cells[(k, mode)] = (np.median(t), np.percentile(t, 99))
        for k in fns:
            c = [cells[(k, m)] for m in ("repeated", "different")]
            out.append(f"| {name} | {str(dtype)[6:]} | {k} | {1e6 * c[0][0]:.1f} | "
                       f"{1e6 * c[0][1]:.1f} | {1e6 * c[1][0]:.1f} | {1e6 * c[1][1]:.1f} | "
                       + ("same actions on 2,000 states" if same and k == "now" else
                          "" if same else "**actions differ**") + " |")
        print(f"  one-state before/now {name} {dtype}: done", file=sys.stderr, flush=True)
    return out


ONE_STATE_HEAD = ["| policy | dtype | one-state path | repeated state, median (us) | p99 (us) | "
                  "different states, median (us) | p99 (us) | |",
                  "|---|---|---|---:|---:|---:|---:|---|"]


def bench_real(name: str, sol: Solution, calls: int, n_check: int = 2000) -> list[str]:
    """The real paper-grid policy: its runtime against brute force, and the search table."""
    proj = projection_spec(PAPER)
    pol = Policy(sol, project=lambda x: project(x, PAPER, validate=False))
    brute = Policy(sol, ttgo=EXACT, project=pol.project)
    t0 = time.perf_counter()
    rt = PolicyRuntime.from_solution(sol, projection=proj)
    for dtype in (torch.float64, torch.float32):
        rt.act(states(1, seed=0)[0].to(dtype))  # builds the one-state tables
    build = time.perf_counter() - t0
    x = states(n_check, seed=1)
    want = brute.act(x)
    batch = bool(torch.equal(rt.act(x), want))
    single = bool(torch.equal(torch.stack([rt.act(s) for s in x]), want))
    d = rt.describe()
    lines = [f"**{name}**: {d['method']} enumeration of {rt.n_actions:,} actions, rank "
             f"{rt.rank} at the state/action split, ranks {d['ranks']}. Runtime actions equal "
             f"brute force (`Policy`, EXACT) on {n_check:,} random states: batch path "
             f"**{batch}**, one-state path (one call per state, the search `auto` chose) "
             f"**{single}**. Runtime construction with both dtypes' one-state tables (the "
             f"pruner's included): {build:.2f} s.", ""]
    full = PolicyRuntime.from_solution(sol, projection=proj, search="full")
    cells = []
    for dtype in (torch.float64, torch.float32):
        xd = x[:1000].to(dtype)
        fs = {"auto": rt.act, "full": full.act, "brute": brute.act}
        t = {k: [] for k in fs}
        for _ in range(3):  # interleaved: the shared machine's drift hits all three alike
            for k, f in fs.items():
                t[k].append(best_of(lambda xd=xd, f=f: f(xd), 1 if k == "brute" else 5))
        t = {k: min(v) for k, v in t.items()}
        cells.append(f"{str(dtype)[6:]}: runtime {1e3 * t['auto']:.2f} ms (batch search "
                     f"`{rt.batch_plan(dtype)['search']}`), with the full product "
                     f"{1e3 * t['full']:.2f} ms ({t['full'] / t['auto']:.1f}x), brute force "
                     f"(`Policy`, EXACT) {1e3 * t['brute']:.2f} ms ({t['brute'] / t['auto']:.1f}x)")
    lines += ["1,000 states (one batch, interleaved, best of 15 / 3): " + "; ".join(cells) + ".",
              ""]
    del full
    del rt, pol, brute  # the search table builds its own runtimes
    return lines + search_rows(sol, PAPER, calls)


def bench_policy(name: str, sol: Solution, params, folder: Path, calls: int,
                 n_check: int = 10_000) -> list[str]:
    """Rows of the latency tables for one policy, both dtypes."""
    proj = projection_spec(params)
    pol = Policy(sol, project=lambda x: project(x, params, validate=False))
    brute = Policy(sol, ttgo=EXACT, project=pol.project)
    rt = PolicyRuntime.from_solution(sol, projection=proj)
    x = states(100_000, seed=1)
    check = x[:n_check]
    same = bool(torch.equal(rt.act(check), brute.act(check)))
    parts = [rt.scores(check[s : s + 500]) for s in range(0, check.shape[0], 500)]
    best = torch.cat([p.max(1).values for p in parts])
    mean = torch.cat([p.mean(1) for p in parts])
    del parts
    got = brute.advantage(project(check, params), pol.act(check))
    rel_gap = (best - got) / (best - mean).clamp(min=1e-12)
    lines = [f"**{name}**: {rt.describe()['method']} enumeration of "
             f"{rt.n_actions:,} actions, rank {rt.rank} at the state/action split, ranks "
             f"{rt.describe()['ranks']}, {rt.describe()['multiply_adds_per_state']:,} "
             f"multiply-adds per state. Runtime actions equal brute force on {n_check:,} random "
             f"states: **{same}**. `Policy.act` (TTGO) is optimal on "
             f"{100 * float((rel_gap <= 1e-12).double().mean()):.1f} % of them (mean relative "
             f"gap {float(rel_gap.mean()):.2e}).", ""]
    lines += ["| dtype | method | 1 state median (us) | 1 state p99 (us) | batch 1 (ms) | "
              "batch 100 (ms) | batch 1,000 (ms) | batch 100,000 (ms) |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    measured: dict = {}
    for dtype in (torch.float64, torch.float32):
        xd = x.to(dtype)
        one = xd[0]
        sess, _ = onnx_session(rt, dtype, folder)
        methods = [("Policy.act (TTGO)", pol.act, min(calls, 1000)),
                   ("brute force (Policy, EXACT)", brute.act, min(calls, 1000)),
                   ("runtime", rt.act, calls)]
        if sess is not None:
            methods.append(("ONNX (onnxruntime)",
                            lambda s, sess=sess: onnx_act(sess, s), calls))
        for label, f, n in methods:
            one_in = one.unsqueeze(0) if label.startswith("ONNX") else one
            med, p99 = per_call(lambda f=f, o=one_in: f(o), n)
            cells, last, prev_nb = [], 0.0, 1
            for nb in BATCHES:
                xb = xd[:nb]
                if last * nb / max(prev_nb, 1) > 30.0:  # would take minutes: skipped
                    cells.append("—")
                    continue
                reps = 1 if nb >= 100_000 else (3 if label.startswith(("Policy", "brute")) else 10)
                last, prev_nb = best_of(lambda f=f, xb=xb: f(xb), reps), nb
                cells.append(f"{1e3 * last:.3f}")
                measured[(dtype, label, nb)] = last
            measured[(dtype, label, "one")] = med
            print(f"  {name} {dtype} {label}: done", file=sys.stderr, flush=True)
            lines.append(f"| {str(dtype)[6:]} | {label} | {1e6 * med:.1f} | {1e6 * p99:.1f} | "
                         + " | ".join(cells) + " |")
    lines += ["", f"Cost model (`ttdp/runtime/cost.py`): `method=\"auto\"` chose "
              f"**{rt.method}** ({rt.method_reason}). Predicted / measured (float64; "
              "TTGO measured as `Policy.act`):"]
    pred = rt.predicted
    pairs = [("exact, 1 state", pred["exact_1"], ("runtime", "one")),
             ("exact, 1,000 states", pred["exact_1000"], ("runtime", 1000)),
             ("TTGO, 1 state", pred["ttgo_1"], ("Policy.act (TTGO)", "one")),
             ("TTGO, 1,000 states", pred["ttgo_1000"], ("Policy.act (TTGO)", 1000))]
    cells = []
    for label, p_s, (m, key) in pairs:
        got = measured.get((torch.float64, m, key))
        cells.append(f"{label} {1e3 * p_s:.3f} / " + (f"{1e3 * got:.3f} ms" if got else "—"))
    lines += ["; ".join(cells) + ".", ""]
    lines += ["Where the runtime's 1,000-state batch goes (ms per stage, the best of 30 (5 on "
              "the paper-size grid) for each stage and for the whole call separately, so a load "
              "spike shows as a total above the sum; "
              "*before*: the torch batch path of the previous version, still used on non-CPU "
              "devices; *now*: the CPU path of `ttdp/runtime/_cpu.py`):", ""]
    lines += stage_rows(rt, x, reps=30 if rt.n_actions < 5000 else 5)
    if rt.rank * rt.n_actions >= PRUNE_MIN:
        lines += ["", "One-state search (`ttdp/runtime/_prune.py`):", ""]
        lines += search_rows(sol, params, calls)
    return lines


def paper_evaluation(path: str, episodes: int = 200) -> list[str]:
    """The ``paper`` run's evaluation (its trajectories end at the goal, where the advantage
    is nearly flat: the states the pruned batch search finds hardest) with the batch search
    ``auto`` chose and with the full product, the domain constraint enforced in both."""
    rows = []
    for search in ("auto", "full"):
        rt, run = load_runtime(path, search=search)
        t0 = time.perf_counter()
        res = evaluate_policy(rt, run.preset, episodes=episodes, which="full")
        plan = rt.batch_plan(torch.float64)
        rows.append(f"| {search} (`{plan['search']}`) | {time.perf_counter() - t0:.1f} | "
                    f"{100 * res.metrics.success_rate:.1f} % |")
        print(f"  paper evaluation, search {search}: done", file=sys.stderr, flush=True)
    return [f"`paper` run evaluation (`{path}`, {episodes} episodes of 2,000 steps, `--set "
            f"full`, float64; batches of {episodes} states, ending at the goal):", "",
            "| batch search | seconds | success |", "|---|---:|---:|", *rows]


def _where() -> str:
    """The process's CPU affinity and niceness (a pinned or reniced run says so)."""
    if not hasattr(os, "sched_getaffinity"):
        return f"nice {os.nice(0)}"
    pol = {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO",
           os.SCHED_RR: "SCHED_RR"}.get(os.sched_getscheduler(0), "other")
    prio = os.sched_getparam(0).sched_priority
    return (f"CPUs {sorted(os.sched_getaffinity(0))}, nice {os.nice(0)}, scheduler {pol}"
            + (f" priority {prio}" if prio else ""))


def one_state_table(a, policy_file: Path) -> list[str]:
    """The one-state before / now table of the README policy (from its exported file) and,
    with ``--paper``, of the synthetic paper-size policy and the real paper-grid ones."""
    rts = [(f"`{a.run}`", PolicyRuntime.load(policy_file))]
    if a.paper:
        proj = projection_spec(PAPER)
        rts.append(("synthetic paper-size, rank 100",
                    PolicyRuntime.from_solution(paper_solution(), projection=proj)))
        for ck in a.paper_checkpoints:
            if Path(ck).is_file():
                rt = PolicyRuntime.from_solution(Solution.load(ck), projection=proj)
                rts.append((f"`{ck}` (rank {rt.rank} at the split, max "
                            f"{max(rt.describe()['ranks'])})", rt))
    lines = ["One state, the previous one-state path (*before*: "
             "`benchmarks/_one_state_before.py`, the code of commit 87eff66) against the current "
             f"one (*now*), in this run, interleaved in blocks of {a.calls // 10:,} calls; "
             f"{a.calls:,} calls per cell (`act` on a NumPy state, with validation and "
             "projection); *different states*: a new random state each call (the state's "
             "slices and the candidates change: memory-bound):", "", *ONE_STATE_HEAD]
    for name, rt in rts:
        lines += one_state_rows(name, rt, a.calls)
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", help="a trained run directory (the README's quick run)")
    ap.add_argument("--paper", action="store_true", help="add the paper-size synthetic policy")
    ap.add_argument("--evaluate", action="store_true",
                    help="time the README's 1,000-episode evaluation, before and after")
    ap.add_argument("--paper-checkpoints", nargs="*",
                    default=["runs/paper/checkpoint.pt", "runs/la4/checkpoint.pt"],
                    help="checkpoints of paper-preset runs (with --paper; missing: skipped)")
    ap.add_argument("--paper-run", default="runs/paper",
                    help="a paper-preset run directory whose evaluation --evaluate times with "
                         "--paper (missing: skipped)")
    ap.add_argument("--calls", type=int, default=10_000, help="calls for the one-state timing")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--one-state-only", action="store_true",
                    help=f"only the one-state before / now table (written to {SECTION_ONE!r}; "
                         "meant for a pinned, real-time run: taskset -c 1 chrt -f 1 ...)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    pol, run = load_policy(a.run)
    out: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        f = folder / "policy.ttdp"
        rep = export_run(a.run, f)
        one = one_state_table(a, f)
        if a.one_state_only:
            load1 = os.getloadavg()
            text = "\n".join([
                f"`python benchmarks/bench_policy.py {a.run}{' --paper' if a.paper else ''} "
                f"--one-state-only --threads {a.threads}`: the one-state table alone, {_where()}, "
                f"load average {load0[0]:.1f} before / {load1[0]:.1f} after, "
                f"{time.perf_counter() - t_start:.0f} s in all (a real-time scheduler keeps the "
                "other processes of the shared machine off this CPU while the run lasts: the "
                "p99 of a control loop that has its core; the section above is a plain run).",
                "", *one])
            print(text)
            if not a.no_write:
                write_section(SECTION_ONE, text)
            return
        load_s = statistics.median(
            best_of(lambda: PolicyRuntime.load(f), 1) for _ in range(5))
        x0 = states(1000, seed=3)

        def first_calls() -> None:
            r = PolicyRuntime.load(f)
            r.act(x0[0])
            r.act(x0)
            r.act(x0.float())

        first_s = statistics.median(best_of(first_calls, 1) for _ in range(3)) - load_s
        out.append(f"Exported file of `{a.run}` (preset `{run.preset.name}`): "
                   f"{rep['bytes'] / 1e6:.2f} MB ({rep['dtype']}); `PolicyRuntime.load` "
                   f"{1e3 * load_s:.1f} ms (median of 5: read, verify, contract the action side); "
                   f"the tables of the one-state and batch paths are built on first use "
                   f"(+{1e3 * first_s:.0f} ms for both dtypes, the first calls included).")
        out.append("")
        out += one
        out.append("")
        out += bench_policy(f"`{run.preset.name}` policy ({a.run})", pol.solution,
                            run.preset.params, folder, a.calls)
        if a.paper:
            print("  paper-size policy ...", file=sys.stderr, flush=True)
            out.append("")
            sol = paper_solution()
            t0 = time.perf_counter()
            PolicyRuntime.from_solution(sol, projection=projection_spec(PAPER))
            out.append(f"Runtime precomputation for the paper-size TT: "
                       f"{1e3 * (time.perf_counter() - t0):.0f} ms.")
            out.append("")
            out += bench_policy("paper-size synthetic policy (rank 100)", sol, PAPER, folder,
                                a.calls, n_check=2_000)
            for ck in a.paper_checkpoints:
                if not Path(ck).is_file():
                    print(f"  {ck}: not found, its rows are skipped", file=sys.stderr)
                    continue
                print(f"  real paper policy {ck} ...", file=sys.stderr, flush=True)
                real = Solution.load(ck)
                out += ["", *bench_real(f"real `paper` policy ({ck}, iteration "
                                        f"{real.iterations})", real, a.calls)]
    if a.evaluate:
        print("  evaluation ...", file=sys.stderr, flush=True)
        rt, _ = load_runtime(a.run)
        secs, rates = [], []
        for p in (pol, rt):
            t0 = time.perf_counter()
            res = evaluate_policy(p, run.preset, episodes=1000, which="full")
            secs.append(time.perf_counter() - t0)
            rates.append(res.metrics.success_rate)
        out += ["", "README evaluation (`ttdp evaluate RUN_DIR --episodes 1000 --set full`, "
                    "1,000 episodes of 2,000 steps):", "",
                "| policy | seconds | success |", "|---|---:|---:|",
                f"| Policy.act (TTGO, before) | {secs[0]:.1f} | {100 * rates[0]:.1f} % |",
                f"| runtime (exact, now) | {secs[1]:.1f} | {100 * rates[1]:.1f} % |"]
        if a.paper and a.paper_run and (Path(a.paper_run) / "run.json").is_file():
            out += ["", *paper_evaluation(a.paper_run)]
    load1 = os.getloadavg()
    head = (f"`python benchmarks/bench_policy.py {a.run}{' --paper' if a.paper else ''}"
            f"{' --evaluate' if a.evaluate else ''} --threads {a.threads}`: torch "
            f"{torch.__version__}, CPU ({platform.machine()}, {os.cpu_count()} cores), "
            f"{a.threads} thread(s), load average {load0[0]:.1f} before / {load1[0]:.1f} after "
            f"(the machine is shared: compare rows of one run, not absolute numbers), {_where()}, "
            f"{time.perf_counter() - t_start:.0f} s in all. One-state timings are per call "
            f"({a.calls:,} calls; 1,000 for the two `Policy` rows); batch timings are the best "
            f"of 3-10 repetitions (1 for 100,000 states); ONNX gets batches above {ONNX_CHUNK:,} "
            f"states in chunks of {ONNX_CHUNK:,}.")
    text = "\n".join([head, ""] + out)
    print(text)
    if not a.no_write:
        write_section(SECTION, text)


if __name__ == "__main__":
    main()
