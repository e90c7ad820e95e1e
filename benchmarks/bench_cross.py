"""TT-Cross benchmark: ttdp.tt.cross against tntorch, teneva and torchtt in the same run.

Five functions (the TT-engine issue): (a) 5-D mixed reward-like, (b) 8-D smooth, (c) 6-D
Rosenbrock, (d) 10-D sum of sines, (e) 7-D max(0, 1 - |x|_1 / 3). For each and eps in
{1e-3, 1e-5}, each method runs with seeds 0..repeats-1: function evaluations (points passed to
the function, repeats included), wall seconds, max TT rank, the method's own stop reason, and
the relative error on the same 100,000 held-out random grid points for every method (not the
libraries' self-reported errors). Every method is warmed up once (untimed) on (b) first. A peer
that is not installed is skipped with a message.

Usage: ``python benchmarks/bench_cross.py [--repeats 3] [--threads 1] [--only abcde]
[--no-write]``. Writes the ``## TT-Cross`` section of benchmarks/RESULTS.md (only that section).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import time
import warnings
from collections.abc import Callable

# BLAS threads of numpy (teneva) must be set before numpy loads.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.tt import TT, Axis, Grid, cross, eval_indices  # noqa: E402

SECTION = "## TT-Cross"
N_TEST = 100_000
MAX_RANK = 100

try:
    import tntorch
except Exception as exc:  # noqa: BLE001 - any import failure means "skip this peer"
    tntorch = None
    TNTORCH_ERR = f"{type(exc).__name__}: {exc}"
try:
    import teneva
except Exception as exc:  # noqa: BLE001
    teneva = None
    TENEVA_ERR = f"{type(exc).__name__}: {exc}"
try:
    with warnings.catch_warnings():  # it warns at import that its C++ extension is not built
        warnings.simplefilter("ignore")
        import torchtt
        import torchtt.interpolate
except Exception as exc:  # noqa: BLE001
    torchtt = None
    TORCHTT_ERR = f"{type(exc).__name__}: {exc}"
# ttpy (rect_cross, multifuncrs) is not installable here: its setup.py needs numpy.distutils
# (gone since numpy 2.0, and numpy is 2.x beside the pinned torch) and a Fortran compiler.
TTPY_NOTE = (
    "ttpy 1.2.1 not installable here: its build needs numpy.distutils (removed in numpy 2.x, "
    "the numpy beside the pinned torch) and a Fortran compiler; nor is maxvolpy 0.3.8, which "
    "would speed up tntorch's cross (its build reads numpy.__config__.lapack_opt_info, gone in "
    "numpy 2.x)"
)


# ----- the functions --------------------------------------------------------------------------
def _u(lo: float, hi: float, n: int, name: str) -> Axis:
    return Axis.uniform(lo, hi, n, name=name)


def f_a(x: torch.Tensor) -> torch.Tensor:
    px, py, th, c1, c2 = x.unbind(1)
    return -torch.sqrt(px**2 + py**2 + th**2) * (1 + 0.1 * (c1 != c2).to(x.dtype))


def f_b(x: torch.Tensor) -> torch.Tensor:
    return torch.exp(-(x**2).sum(1) / 8) * torch.cos(x.sum(1))


def f_c(x: torch.Tensor) -> torch.Tensor:
    return (100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2).sum(1)


def f_d(x: torch.Tensor) -> torch.Tensor:
    return torch.sin(x * torch.arange(1, x.shape[1] + 1, dtype=x.dtype)).sum(1)


def f_e(x: torch.Tensor) -> torch.Tensor:
    return torch.clamp(1 - x.abs().sum(1) / 3, min=0)


FUNCTIONS: dict[str, tuple[str, Callable, Grid]] = {
    "a": (
        "5-D -sqrt(x²+y²+θ²)(1+0.1[c1≠c2]), 200³×4×4",
        f_a,
        Grid.of(
            _u(-0.5, 0.5, 200, "x"),
            _u(-0.5, 0.5, 200, "y"),
            _u(-math.pi, math.pi, 200, "th"),
            Axis.discrete([0, 1, 2, 3], name="c1"),
            Axis.discrete([0, 1, 2, 3], name="c2"),
        ),
    ),
    "b": ("8-D exp(-|x|²/8)cos(Σx), [-2,2], 50", f_b, Grid.of(*[_u(-2, 2, 50, "x")] * 8)),
    "c": ("6-D Rosenbrock, [-2,2], 100", f_c, Grid.of(*[_u(-2, 2, 100, "x")] * 6)),
    "d": ("10-D Σ sin(i x_i), [-1,1], 64", f_d, Grid.of(*[_u(-1, 1, 64, "x")] * 10)),
    "e": ("7-D max(0, 1-|x|₁/3), [-1,1], 40", f_e, Grid.of(*[_u(-1, 1, 40, "x")] * 7)),
}


# Caps keep the hard function (e) from running for many minutes per repeat.
TNTORCH_MAX_ITER = 25  # its default sweeps (about 15 s on e)
TENEVA_MAX_EVALS = 1_000_000
TENEVA_MAX_SECONDS = 8.0  # checked after each sweep (a sweep on e takes several s)
TORCHTT_NSWP = 20
TORCHTT_MAX_SECONDS = 150.0  # checked after each sweep (its sweeps on e take 20-40 s)
TTDP_MAX_SWEEPS = 60
METHODS = ("ttdp", "tntorch", "teneva", "torchtt")
# stop reasons that claim the target was met (by each method's own test)
CLAIMS = {
    "ttdp": {"converged"},
    "tntorch": {"eps"},
    "teneva": {"e", "conv"},  # conv: its cache saturated (it asks only for points it has seen)
    "torchtt": {"converged"},
}


class Counter:
    """Counts the points a method passes to the function."""

    def __init__(self, fn: Callable) -> None:
        self.fn, self.n = fn, 0

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        self.n += x.shape[0]
        return self.fn(x)


# ----- one run of each method: (evals, seconds, max rank, predictions at test_idx, stop) --------
def run_ttdp(name, fn, grid, eps, test_idx, seed):
    c = Counter(fn)
    t0 = time.perf_counter()
    tt, info = cross(c, grid, eps=eps, max_rank=MAX_RANK, max_sweeps=TTDP_MAX_SWEEPS, seed=seed)
    dt = time.perf_counter() - t0
    pred = eval_indices(tt, test_idx)
    assert c.n == info.evaluations
    return c.n, dt, tt.max_rank, pred, info.stop_reason.value


def run_tntorch(name, fn, grid, eps, test_idx, seed):
    domain = [a.node_tensor() for a in grid.axes]
    c = Counter(fn)
    np.random.seed(seed)
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    t, info = tntorch.cross(
        function=c,
        domain=domain,
        function_arg="matrix",
        eps=eps,
        rmax=MAX_RANK,
        max_iter=TNTORCH_MAX_ITER,
        val_size=1000,
        verbose=False,
        return_info=True,
        suppress_warnings=True,
    )
    dt = time.perf_counter() - t0
    pred = t[test_idx].torch().reshape(-1)
    return c.n, dt, int(max(t.ranks_tt)), pred, "eps" if info["val_eps"] < eps else "max_iter"


def run_teneva(name, fn, grid, eps, test_idx, seed):
    nodes = [a.node_tensor() for a in grid.axes]
    n_calls = [0]

    def f(i: np.ndarray) -> np.ndarray:
        n_calls[0] += i.shape[0]
        idx = torch.as_tensor(i, dtype=torch.long)
        x = torch.stack([nodes[k][idx[:, k]] for k in range(grid.d)], 1)
        return fn(x).numpy()

    info: dict = {}
    t0 = time.perf_counter()

    def time_cap(y, info, opts) -> bool:  # called by teneva after each sweep
        return time.perf_counter() - t0 > TENEVA_MAX_SECONDS

    y0 = teneva.rand(list(grid.shape), 1, seed=seed)
    with np.errstate(all="ignore"):  # its zero trap divides by zero norms
        y = teneva.cross(
            f, y0, m=TENEVA_MAX_EVALS, e=eps, nswp=50, dr_min=1, dr_max=2, info=info,
            cache={}, cb=time_cap,
        )
    y = teneva.truncate(y, eps)
    dt = time.perf_counter() - t0
    pred = torch.as_tensor(teneva.get_many(y, test_idx.numpy()))
    return n_calls[0], dt, int(max(teneva.ranks(y))), pred, str(info.get("stop"))


def run_torchtt(name, fn, grid, eps, test_idx, seed):
    nodes = [a.node_tensor() for a in grid.axes]
    c = Counter(fn)

    def f(i: torch.Tensor) -> torch.Tensor:
        return c(torch.stack([nodes[k][i[:, k].long()] for k in range(grid.d)], 1))

    t0 = time.perf_counter()
    last = {"sweep": -1, "err": math.inf}

    def cb(tt, sweep, err):  # called after each sweep; False stops it
        last.update(sweep=sweep, err=err)
        return False if time.perf_counter() - t0 > TORCHTT_MAX_SECONDS else None

    torch.manual_seed(seed)
    tt = torchtt.interpolate.dmrg_cross(
        f, list(grid.shape), eps=eps, nswp=TORCHTT_NSWP, rmax=MAX_RANK, dtype=torch.float64,
        callback=cb,
    )
    dt = time.perf_counter() - t0
    pred = eval_indices(TT([x.double() for x in tt.cores]), test_idx)
    if last["err"] < eps:
        stop = "converged"  # its own test: the largest change in a sweep below eps
    elif last["sweep"] + 1 >= TORCHTT_NSWP:
        stop = "nswp"
    else:
        stop = "time cap"
    return c.n, dt, int(max(tt.R)), pred, stop


RUNNERS = {"ttdp": run_ttdp, "tntorch": run_tntorch, "teneva": run_teneva, "torchtt": run_torchtt}


# ----- where ttdp's time goes ------------------------------------------------------------------
def _category(key: tuple) -> str | None:
    """Category of a profiled Python function ``(file, line, name)``; ``None``: a builtin or a
    library function, whose time goes to its callers' categories."""
    f, _, name = key
    base = os.path.basename(f)
    if base == "bench_cross.py":
        return "the function itself"
    if base == "_cross_eval.py":
        return "evaluator: checks, chunking" if name in ("_evaluate", "_check") else "point cache"
    if base in ("evaluate.py", "kernels.py", "_kernels.py"):
        return "TT at sample points (validation, checks)"
    if base == "_cross_tci.py":
        if name in ("core", "cores", "skeleton"):
            return "cores: skeleton SVD, pinv"
        if name in ("_select", "set_from_tt"):
            return "maxvol"
        return "pivot search, index bookkeeping"
    if base == "maxvol.py":
        return "maxvol"
    if base in ("_cross_valid.py", "_cross_run.py", "_cross_pivots.py", "cross.py"):
        return "validation, check, sweep control"
    if base in ("round.py", "ops.py", "tensor.py"):
        return "rounding, TT ops"
    return None


def profile_ttdp(only: str) -> tuple[int, dict[str, float]]:
    """CPU seconds of ttdp's cross on each function, both eps, seed 0, under cProfile (CPU
    clock, so other processes on the machine count less), by category; and the evaluations."""
    import cProfile
    import pstats

    prof = cProfile.Profile(time.process_time)
    evals = 0
    for name in only:
        _, fn, grid = FUNCTIONS[name]
        for eps in (1e-3, 1e-5):
            prof.enable()
            _, info = cross(fn, grid, eps=eps, max_rank=MAX_RANK, max_sweeps=TTDP_MAX_SWEEPS)
            prof.disable()
            evals += info.evaluations
    acc: dict[str, float] = {}
    for key, (_, _, tt, _, callers) in pstats.Stats(prof).stats.items():
        cat = _category(key)
        if cat is not None:
            acc[cat] = acc.get(cat, 0.0) + tt
        else:
            for ck, v in callers.items():
                c = _category(ck) or "other (torch dispatch, Python)"
                acc[c] = acc.get(c, 0.0) + v[2]
    return evals, acc


# The same profile (profile_ttdp("abcde"), 1 thread) of ttdp on main at 1446ffd, before this
# work, on the same machine under similar load: CPU seconds by category and the evaluations.
# There (e) stopped "stalled" short of eps; here it runs on to a confirmed eps.
BEFORE_EVALS = {"abcd": 91_243, "e": 1_895_882}
BEFORE = {
    "abcd": {
        "point cache": 0.139, "pivot search, index bookkeeping": 0.103,
        "other (torch dispatch, Python)": 0.056, "cores: skeleton SVD, pinv": 0.033,
        "evaluator: checks, chunking": 0.029, "validation, check, sweep control": 0.026,
        "the function itself": 0.020, "rounding, TT ops": 0.013,
        "TT at sample points (validation, checks)": 0.011,
    },
    "e": {
        "point cache": 2.411, "pivot search, index bookkeeping": 0.583,
        "other (torch dispatch, Python)": 0.450, "cores: skeleton SVD, pinv": 0.410,
        "evaluator: checks, chunking": 0.210, "the function itself": 0.103,
        "rounding, TT ops": 0.092, "validation, check, sweep control": 0.053,
        "TT at sample points (validation, checks)": 0.049,
    },
}


def render_profile(after: dict[str, tuple[int, dict[str, float]]]) -> list[str]:
    """Table: CPU seconds by category before (main at 1446ffd) and now, per group."""
    groups = [g for g in ("abcd", "e") if g in after]
    head = "| category |"
    rule = "|---|"
    for g in groups:
        head += f" ({g}) before s | ({g}) now s | ({g}) before us/eval | ({g}) now us/eval |"
        rule += "---:|---:|---:|---:|"
    lines = [head, rule]
    cats = sorted(BEFORE["e"], key=lambda c: -BEFORE["e"][c])
    for c in [*cats, "total"]:
        row = f"| {c} |"
        for g in groups:
            ev, acc = after[g]
            b = sum(BEFORE[g].values()) if c == "total" else BEFORE[g].get(c, 0.0)
            a = sum(acc.values()) if c == "total" else acc.get(c, 0.0)
            row += (
                f" {b:.3f} | {a:.3f} | {1e6 * b / BEFORE_EVALS[g]:.2f} | {1e6 * a / ev:.2f} |"
            )
        lines.append(row)
    row = "| evaluations |"
    for g in groups:
        row += f" {BEFORE_EVALS[g]:,} | {after[g][0]:,} | | |"
    lines.append(row)
    return lines


# ----- driver ---------------------------------------------------------------------------------
def test_points(name: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The held-out points of function ``name``, the same for every method: ``(N_TEST, d)``
    long multi-indices and ``(N_TEST,)`` values."""
    _, fn, grid = FUNCTIONS[name]
    idx = grid.random_indices(N_TEST, torch.Generator().manual_seed(12345))
    return idx, fn(grid.values(idx))


def measure(method: str, name: str, eps: float, repeats: int) -> dict:
    """Runs with seeds ``0..repeats-1``; the median run by evaluations stands for the cell."""
    _, fn, grid = FUNCTIONS[name]
    test_idx, want = test_points(name)
    runs = []
    for seed in range(repeats):
        evals, dt, rank, pred, stop = RUNNERS[method](name, fn, grid, eps, test_idx, seed)
        num = torch.linalg.vector_norm(pred.double() - want)
        err = float(num / torch.linalg.vector_norm(want))
        runs.append({"evals": evals, "seconds": dt, "rank": rank, "error": err, "stop": stop})
    mid = sorted(range(repeats), key=lambda i: runs[i]["evals"])[repeats // 2]
    return {
        **runs[mid],
        "seconds": statistics.median(r["seconds"] for r in runs),
        "runs": runs,
    }


def _err(r: dict) -> float:
    """Error for comparisons: NaN (a peer's division by a zero norm) counts as infinite."""
    e = r["error"]
    return e if math.isfinite(e) else math.inf


def _fmt_int(n: int) -> str:
    return f"{n:,}"


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "load average {:.2f}, {:.2f}, {:.2f}".format(*os.getloadavg())


def run(repeats: int, threads: int, only: str) -> str:
    torch.set_num_threads(threads)
    avail = {"tntorch": tntorch, "teneva": teneva, "torchtt": torchtt}
    errs = {
        "tntorch": globals().get("TNTORCH_ERR"),
        "teneva": globals().get("TENEVA_ERR"),
        "torchtt": globals().get("TORCHTT_ERR"),
    }
    peers = [m for m in METHODS[1:] if avail[m] is not None]
    notes = [f"{m} skipped (not importable: {errs[m]})" for m in METHODS[1:] if m not in peers]
    notes.append(TTPY_NOTE)
    for n in notes:
        print(n, flush=True)
    up0 = _uptime()
    for m in ["ttdp", *peers]:  # warm-up (lazy initialisation of torch, numpy, the libraries)
        _, fn, grid = FUNCTIONS["b"]
        RUNNERS[m]("b", fn, grid, 1e-3, test_points("b")[0][:10], 0)
    rows = []
    t_all = time.perf_counter()
    for name in only:
        for eps in (1e-3, 1e-5):
            res = {}
            for m in ["ttdp", *peers]:
                res[m] = r = measure(m, name, eps, repeats)
                print(
                    f"{name} eps={eps:g} {m:8s} evals={r['evals']:>11,} t={r['seconds']:.3f}s "
                    f"rank={r['rank']} err={r['error']:.2e} stop={r['stop']} "
                    "errors=" + " ".join(f"{x['error']:.1e}" for x in r["runs"]),
                    flush=True,
                )
            rows.append((name, eps, res))
    prof = {g: profile_ttdp(g) for g in ("abcd", "e") if set(g) <= set(only)}
    total = time.perf_counter() - t_all
    return render(rows, peers, notes, repeats, threads, up0, _uptime(), total, prof)


def _ratio(q: float) -> str:
    return f"{q:.2f}" if q >= 0.1 else f"{q:.3f}"


def _reach(res: dict, peers: list[str], eps: float) -> list[str]:
    return [p for p in peers if _err(res[p]) <= eps]


def _stop(m: str, r: dict, eps: float) -> str:
    """The stop reason, flagged where a method claims the target but misses it."""
    false = r["stop"] in CLAIMS[m] and _err(r) > eps
    return f"{r['stop']} (false: error > eps)" if false else r["stop"]


def render(rows, peers, notes, repeats, threads, up0, up1, total, prof) -> str:
    from importlib.metadata import PackageNotFoundError, version

    vers = [f"torch {torch.__version__}"]
    for m in peers:
        try:
            vers.append(f"{m} {version(m)}")
        except PackageNotFoundError:
            vers.append(m)
    lines = [
        SECTION,
        "",
        f"`nice python benchmarks/bench_cross.py --repeats {repeats} --threads {threads}`: "
        f"{', '.join(vers)}; {threads} torch/BLAS thread(s), float64, CPU "
        f"({platform.machine()}, {os.cpu_count()} cores, shared with other work: `uptime` before "
        f"`{up0}`, after `{up1}`); {total:.0f} s in all. Timings on a loaded machine are noisy "
        "(2x between repeats is common); evaluations and errors are not.",
        "",
        f"Every method runs with seeds 0..{repeats - 1}; the row is the median run by evaluations "
        f"(seconds: the median). Evaluations = points passed to the function (repeats included; "
        f"ttdp never repeats one). Error = relative Frobenius error on the same {N_TEST:,} "
        "held-out random grid points for every method (not a library's own estimate). Stop = "
        "the method's own stop reason; `(false: error > eps)` marks a run whose own test says "
        "it met eps (ttdp `converged`, tntorch `eps`, teneva `e` or `conv`, torchtt "
        "`converged`) while its measured error is above eps. Ratios (ttdp row): ttdp / the "
        "fewest-evaluations peer and ttdp / the fastest peer among those whose measured error "
        "is <= eps; `-`: no peer reaches eps.",
        "",
        f"Settings: ttdp `cross(fn, grid, eps=eps, max_rank={MAX_RANK}, "
        f"max_sweeps={TTDP_MAX_SWEEPS})` (defaults otherwise: 1,000 validation points, "
        "fresh-point convergence check). tntorch "
        f"`cross(..., eps=eps, rmax={MAX_RANK}, max_iter={TNTORCH_MAX_ITER}, val_size=1000)`. "
        f"teneva `cross(f, rand(n, 1), m={TENEVA_MAX_EVALS:,}, e=eps, nswp=50, dr_min=1, "
        f"dr_max=2, cache={{}})` then `truncate(Y, eps)`, a {TENEVA_MAX_SECONDS:.0f} s cap "
        f"(callback after each sweep). torchtt `interpolate.dmrg_cross(f, n, eps=eps, "
        f"nswp={TORCHTT_NSWP}, rmax={MAX_RANK})` (pure Python: its C++ extension is not built "
        f"here), a {TORCHTT_MAX_SECONDS:.0f} s cap (callback after each sweep).",
        "",
    ]
    head = "| f | eps | method | evals | seconds | max rank | error | stop | ratio evals | ratio s"
    lines += [head + " |", "|---|---:|---|---:|---:|---:|---:|---|---:|---:|"]
    summary = []
    for name, eps, res in rows:
        ok = _reach(res, peers, eps)
        for m in ["ttdp", *peers]:
            r = res[m]
            ratio_e = ratio_t = ""
            if m == "ttdp":
                if ok:
                    be = min(ok, key=lambda p: res[p]["evals"])
                    bt = min(ok, key=lambda p: res[p]["seconds"])
                    qe = r["evals"] / res[be]["evals"]
                    qt = r["seconds"] / res[bt]["seconds"]
                    ratio_e, ratio_t = f"{_ratio(qe)} ({be})", f"{_ratio(qt)} ({bt})"
                    summary.append((name, eps, qe, be, qt, bt, _err(r) <= eps))
                else:
                    ratio_e = ratio_t = "-"
                    summary.append((name, eps, None, None, None, None, _err(r) <= eps))
            lines.append(
                f"| {name} | {eps:g} | {m} | {_fmt_int(r['evals'])} | {r['seconds']:.3f} | "
                f"{r['rank']} | {r['error']:.1e} | {_stop(m, r, eps)} | {ratio_e} | {ratio_t} |"
            )
    if any(name == "e" for name, _, _ in rows):
        lines += ["", "Every run of (e), the non-smooth function, by seed (held-out error):"]
        lines += ["", "| eps | method | seed | evals | seconds | error | stop |"]
        lines += ["|---:|---|---:|---:|---:|---:|---|"]
    for name, eps, res in rows:
        if name != "e":
            continue
        for m in ["ttdp", *peers]:
            for seed, r in enumerate(res[m]["runs"]):
                lines.append(
                    f"| {eps:g} | {m} | {seed} | {_fmt_int(r['evals'])} | {r['seconds']:.2f} | "
                    f"{r['error']:.1e} | {_stop(m, r, eps)} |"
                )
    lines += ["", "Against the issue's targets (ttdp <= the best peer that reaches eps):", ""]
    for name, eps, qe, be, qt, bt, reached in summary:
        mark = "" if reached else " ttdp's own error is above eps;"
        if qe is None:
            lines.append(f"- ({name}) eps {eps:g}:{mark} no peer reaches eps.")
            continue
        e_ok = "met" if qe <= 1 else "not met"
        t_ok = "met" if qt <= 1 else "not met"
        lines.append(
            f"- ({name}) eps {eps:g}:{mark} evaluations {_ratio(qe)}x {be} ({e_ok}), "
            f"wall time {_ratio(qt)}x {bt} ({t_ok})."
        )
    false = [
        f"({n}, {e:g}, {m}, seed {i})"
        for n, e, res in rows for m in ["ttdp", *peers]
        for i, r in enumerate(res[m]["runs"]) if r["stop"] in CLAIMS[m] and _err(r) > e
    ]
    lines.append(
        "- Runs whose own test claims eps but whose measured error is above it: "
        + (", ".join(false) if false else "none") + "."
    )
    if prof:
        lines += [
            "",
            "Where ttdp's time goes: `profile_ttdp` in this file (cProfile on the CPU clock, "
            "1 thread; each function at both eps, seed 0; a builtin's time goes to its caller's "
            "category), now and on main at 1446ffd before this work (recorded constants, same "
            "machine and load). us/eval = CPU microseconds per function evaluation. Before, (e) "
            "stopped `stalled` short of eps at both eps; now it runs on to a confirmed eps, and "
            "its checks (up to a quarter of the evaluations after sparse error) are the new "
            "`TT at sample points` time.",
            "",
            *render_profile(prof),
        ]
    lines += ["", "Functions:"]
    for name in sorted({r[0] for r in rows}):
        lines.append(f"- ({name}) {FUNCTIONS[name][0]}")
    for n in notes:
        lines.append(f"- {n}")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="seeds per method and cell")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--only", default="abcde", help="subset of the functions, e.g. 'ab'")
    p.add_argument("--no-write", action="store_true", help="print only")
    a = p.parse_args()
    text = run(a.repeats, a.threads, a.only)
    print(text)
    if not a.no_write:
        write_section(SECTION, text)


if __name__ == "__main__":
    main()
