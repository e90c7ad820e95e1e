"""Single-byte corruption of a saved solution: what fraction loads identical data, fails with a
one-line error, or loads different numbers.

Usage::

    python benchmarks/bench_corruption.py RUN_DIR [--flips 3000] [--seed 0] [--no-write]

Takes ``RUN_DIR/solution.pt`` (written with its content hash) and the same file with the hash
entry removed (how files looked before the hash existed), flips one byte at ``--flips`` seeded
random positions (XOR with a random non-zero byte) and loads each with ``Solution.load``:

- *identical*: it loads, and V, A, problem, config, history, RNG state and stop reason equal the
  original (e.g. a flip in zip padding or in a name nobody reads);
- *one-line error*: ``CheckpointError`` with a one-line message;
- *different data*: it loads, but something differs (a silent wrong answer);
- *other*: any other exception, a multi-line message, or a load that takes over 10 s.

Writes the ``## Corruption`` section of ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import torch

from ttdp.dp import Solution
from ttdp.dp.checkpoint import CheckpointError

SECTION = "## Corruption"


def _same(a: Solution, b: Solution) -> bool:
    def eq(x, y):
        return len(x.cores) == len(y.cores) and all(
            torch.equal(p, q) for p, q in zip(x.cores, y.cores, strict=True))

    return (eq(a.V, b.V) and eq(a.A, b.A) and a.V.grid == b.V.grid and a.A.grid == b.A.grid
            and a.problem == b.problem and a.fingerprint == b.fingerprint
            and a.config == b.config and a.history == b.history
            and a.stop_reason == b.stop_reason and a.iterations == b.iterations
            and torch.equal(a.rng_state, b.rng_state))


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def classify(data: bytes, ref: Solution, flips: int, seed: int, tmp: Path) -> Counter:
    rng = random.Random(seed)
    out: Counter = Counter()
    bad = tmp / "flip.pt"
    signal.signal(signal.SIGALRM, _alarm)
    for _ in range(flips):
        b = bytearray(data)
        b[rng.randrange(len(b))] ^= rng.randrange(1, 256)
        bad.write_bytes(bytes(b))
        signal.alarm(10)
        try:
            got = Solution.load(bad)
        except CheckpointError as e:
            out["one-line error" if "\n" not in str(e) else "other"] += 1
        except _Timeout:
            out["other"] += 1
        except Exception:  # noqa: BLE001 - counted: any other exception is a defect
            out["other"] += 1
        else:
            try:
                same = _same(got, ref)
            except Exception:  # noqa: BLE001 - fields that cannot even be compared differ
                same = False
            out["identical" if same else "different data"] += 1
        finally:
            signal.alarm(0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run")
    ap.add_argument("--flips", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    src = Path(a.run) / "solution.pt"
    ref = Solution.load(src)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        state = torch.load(src, weights_only=True)
        if "sha256" not in state:
            sys.exit(f"{src} has no content hash: write it with this version of ttdp first")
        del state["sha256"]
        legacy = tmp / "legacy.pt"
        torch.save(state, legacy)
        files = {"with hash": src.read_bytes(), "without hash (old format)": legacy.read_bytes()}
        results = {k: classify(v, ref, a.flips, a.seed, tmp) for k, v in files.items()}
    cats = ("identical", "one-line error", "different data", "other")
    lines = [
        f"`python benchmarks/bench_corruption.py RUN_DIR --flips {a.flips} --seed {a.seed}`: "
        f"RUN_DIR a `tiny` run; torch {torch.__version__}, {platform.machine()} CPU, load "
        f"average {load0:.1f} before / {os.getloadavg()[0]:.1f} after, "
        f"{time.perf_counter() - t0:.0f} s. One byte of `solution.pt` XOR-ed with a random "
        "non-zero byte at a seeded random position, then `Solution.load` (*identical*: loads "
        "and every field equals the original; *different data*: loads other numbers or "
        "settings, a silent wrong answer; *other*: another exception or a multi-line message).",
        "",
        "| file | bytes | flips | " + " | ".join(cats) + " |",
        "|---|---:|---:|" + "---:|" * len(cats),
    ]
    for name, c in results.items():
        n = sum(c.values())
        cells = " | ".join(f"{c[k]:,} ({100 * c[k] / n:.1f}%)" for k in cats)
        lines.append(f"| {name} | {len(files[name]):,} | {n:,} | {cells} |")
    text = "\n".join(lines)
    print(text)
    if not a.no_write:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from _results import write_section

        write_section(SECTION, text)


if __name__ == "__main__":
    main()
