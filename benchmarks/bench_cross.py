"""TT-Cross benchmark: ttdp.tt.cross against tntorch.cross and teneva.cross in the same run.

Five functions (the TT-engine issue): (a) 5-D mixed reward-like, (b) 8-D smooth, (c) 6-D
Rosenbrock, (d) 10-D sum of sines, (e) 7-D max(0, 1 - |x|_1 / 3). For each and eps in
{1e-3, 1e-5}: function evaluations (points passed to the function, repeats included), wall
seconds (median of the repeats), max TT rank and relative error on 10,000 random grid points.
A peer that is not installed is skipped with a message.

Usage: ``python benchmarks/bench_cross.py [--repeats 3] [--threads 1] [--only abc] [--no-write]``.
Writes the ``## TT-Cross`` section of benchmarks/RESULTS.md (only that section).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from collections.abc import Callable

# BLAS threads of numpy (teneva) must be set before numpy loads.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from _results import write_section  # noqa: E402  (benchmarks/ is on sys.path)

from ttdp.tt import Axis, Grid, cross, eval_indices  # noqa: E402

SECTION = "## TT-Cross"
N_TEST = 10_000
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

# Caps keep the hard function (e) from running for minutes per repeat.
TNTORCH_MAX_ITER: dict[str, int] = {}  # its default 25 sweeps everywhere (about 15 s on e)
TENEVA_MAX_EVALS = {"e": 1_000_000}  # 1,000,000 elsewhere too
TENEVA_MAX_SECONDS = 8.0  # checked after each sweep (a sweep on e takes several s)
TTDP_MAX_SWEEPS = 60


class Counter:
    """Counts the points a method passes to the function."""

    def __init__(self, fn: Callable) -> None:
        self.fn, self.n = fn, 0

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        self.n += x.shape[0]
        return self.fn(x)


# ----- one run of each method -------------------------------------------------------------------
def run_ttdp(fn, grid, eps, test_idx, seed):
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
        max_iter=TNTORCH_MAX_ITER.get(name, 25),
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
            f,
            y0,
            m=TENEVA_MAX_EVALS.get(name, 1_000_000),
            e=eps,
            nswp=50,
            dr_min=1,
            dr_max=2,
            info=info,
            cache={},
            cb=time_cap,
        )
    y = teneva.truncate(y, eps)
    dt = time.perf_counter() - t0
    pred = torch.as_tensor(teneva.get_many(y, test_idx.numpy()))
    return n_calls[0], dt, int(max(teneva.ranks(y))), pred, str(info.get("stop"))


# ----- driver ---------------------------------------------------------------------------------
def measure(method: str, name: str, eps: float, repeats: int) -> dict | None:
    _, fn, grid = FUNCTIONS[name]
    test_idx = grid.random_indices(N_TEST, torch.Generator().manual_seed(12345))
    want = fn(grid.values(test_idx))
    runs = []
    for rep in range(repeats):
        if method == "ttdp":
            out = run_ttdp(fn, grid, eps, test_idx, rep)
        elif method == "tntorch":
            out = run_tntorch(name, fn, grid, eps, test_idx, rep)
        else:
            out = run_teneva(name, fn, grid, eps, test_idx, rep)
        evals, dt, rank, pred, stop = out
        err = float(torch.linalg.vector_norm(pred.double() - want) / torch.linalg.vector_norm(want))
        runs.append((evals, dt, rank, err, stop))
    mid = sorted(range(repeats), key=lambda i: runs[i][0])[repeats // 2]  # median by evaluations
    return {
        "evals": runs[mid][0],
        "seconds": statistics.median(r[1] for r in runs),
        "rank": runs[mid][2],
        "error": runs[mid][3],
        "stop": runs[mid][4],
    }


def _fmt_int(n: int) -> str:
    return f"{n:,}"


def run(repeats: int, threads: int, only: str) -> str:
    torch.set_num_threads(threads)
    peers = []
    notes = []
    if tntorch is not None:
        peers.append("tntorch")
    else:
        notes.append(f"tntorch skipped (not importable: {TNTORCH_ERR})")
    if teneva is not None:
        peers.append("teneva")
    else:
        notes.append(f"teneva skipped (not importable: {TENEVA_ERR})")
    for n in notes:
        print(n, flush=True)
    rows = []
    t_all = time.perf_counter()
    load0 = os.getloadavg()[0]
    for name in only:
        for eps in (1e-3, 1e-5):
            res = {}
            for m in ["ttdp", *peers]:
                res[m] = measure(m, name, eps, repeats)
                r = res[m]
                print(
                    f"{name} eps={eps:g} {m:8s} evals={r['evals']:>10,} t={r['seconds']:.3f}s "
                    f"rank={r['rank']} err={r['error']:.2e} stop={r['stop']}",
                    flush=True,
                )
            rows.append((name, eps, res))
    load1 = os.getloadavg()[0]
    total = time.perf_counter() - t_all
    return render(rows, peers, notes, repeats, threads, load0, load1, total)


def _best_peer(res: dict, peers: list[str], eps: float, key: str) -> str | None:
    """Peer with the least ``key`` among those at least as accurate as ttdp (or eps)."""
    if not peers:
        return None
    bar = max(eps, _err(res["ttdp"]))
    ok = [p for p in peers if _err(res[p]) <= bar]
    if ok:
        return min(ok, key=lambda p: res[p][key])
    return min(peers, key=lambda p: _err(res[p]))  # none as accurate: the most accurate


def _err(r: dict) -> float:
    """Error for comparisons: NaN (a peer's division by a zero norm) counts as infinite."""
    e = r["error"]
    return e if math.isfinite(e) else math.inf


def render(rows, peers, notes, repeats, threads, load0, load1, total) -> str:
    vers = [f"torch {torch.__version__}"]
    if tntorch is not None:
        vers.append(f"tntorch {getattr(tntorch, '__version__', '1.1.2')}")
    if teneva is not None:
        vers.append(f"teneva {getattr(teneva, '__version__', '?')}")
    lines = [
        SECTION,
        "",
        f"`python benchmarks/bench_cross.py --repeats {repeats} --threads {threads}`: "
        f"{', '.join(vers)}; {threads} torch/BLAS thread(s), float64, CPU "
        f"({platform.machine()}, {os.cpu_count()} cores, shared: load average {load0:.1f} "
        f"before / {load1:.1f} after); {total:.0f} s in all.",
        "",
        "Evaluations = points passed to the function (repeats included; ttdp never repeats "
        "one). Seconds = wall time, median of "
        f"{repeats}. Error = relative Frobenius error on {N_TEST:,} random grid points. "
        "ratio = ttdp / best peer, where the best peer is the one with the fewest evaluations "
        "(ratio evals) or seconds (ratio s) among the peers at least as accurate as ttdp (or "
        "eps); `*`: no peer is, the ratio is then to the most accurate peer.",
        "",
        f"Settings: ttdp `cross(fn, grid, eps=eps, max_rank={MAX_RANK}, "
        f"max_sweeps={TTDP_MAX_SWEEPS})` (1,000 validation points included). tntorch "
        f"`cross(..., eps=eps, rmax={MAX_RANK}, max_iter=25, val_size=1000)` (max_iter = 25 is "
        f"its default and the cap). teneva `cross(f, rand(n, 1), m=1e6, e=eps, nswp=50, "
        f"dr_min=1, dr_max=2, cache={{}})` then `truncate(Y, eps)`, cap m = "
        f"{TENEVA_MAX_EVALS['e']:,} on (e), and a {TENEVA_MAX_SECONDS:.0f} s cap (callback "
        "after each sweep).",
        "",
    ]
    head = (
        "| f | eps | method | evals | seconds | max rank | error | stop | ratio evals | ratio s |"
    )
    lines += [head, "|---|---:|---|---:|---:|---:|---:|---|---:|---:|"]
    for name, eps, res in rows:
        best_e = _best_peer(res, peers, eps, "evals")
        best_t = _best_peer(res, peers, eps, "seconds")
        for m in ["ttdp", *peers]:
            r = res[m]
            ratio_e = ratio_t = ""
            if m == "ttdp" and best_e is not None:
                star = "" if _err(res[best_e]) <= max(eps, r["error"]) else "*"
                ratio_e = f"{r['evals'] / res[best_e]['evals']:.2f} ({best_e}){star}"
                ratio_t = f"{r['seconds'] / res[best_t]['seconds']:.2f} ({best_t}){star}"
            lines.append(
                f"| {name} | {eps:g} | {m} | {_fmt_int(r['evals'])} | {r['seconds']:.3f} | "
                f"{r['rank']} | {r['error']:.1e} | {r['stop']} | {ratio_e} | {ratio_t} |"
            )
    lines += ["", "Functions:"]
    for name in sorted({r[0] for r in rows}):
        lines.append(f"- ({name}) {FUNCTIONS[name][0]}")
    for n in notes:
        lines.append(f"- {n}")
    return "\n".join(lines) + "\n"




def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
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
