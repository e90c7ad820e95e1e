"""How exactly MuJoCo's one-step transition is invariant under moves of the table plane.

:class:`ttdp.sim.mujoco_invariant.InvariantMujocoStep` runs every MuJoCo step from the
canonical pose (block at the origin, ``s_theta = 0``) and moves the result back; this compares
it with :class:`ttdp.sim.mujoco_step.MujocoStep` run at the pose itself, on seeded states whose
``p_y, face`` and actions are nodes of the ``quick`` grid, pusher touching (``p_x = x_touch``,
the steps where the physics runs), block anywhere in ``[-0.5, 0.5]^2`` m, under three groups of
moves: translations only, translations and quarter turns, translations and any rotation.
Writes the ``## MuJoCo as the forward model`` invariance table to stdout as Markdown rows and
the numbers to ``--out`` (JSON)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_mujoco_invariance.py --states 3000 \\
        --out benchmarks/mujoco_invariance.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ttdp._io import atomic_write_text  # noqa: E402
from ttdp.sim.mujoco_invariant import InvariantMujocoStep  # noqa: E402
from ttdp.sim.mujoco_step import MujocoStep  # noqa: E402
from ttdp.systems.pusher_slider import PAPER  # noqa: E402
from ttdp.systems.pusher_slider.grids import QUICK_GRID  # noqa: E402

MOVES = ("translation", "translation + quarter turns", "translation + any rotation")


def deviations(n: int, move: str, seed: int = 0, params=PAPER) -> dict:
    """Wrapper vs direct MuJoCo on ``n`` touching states: the distribution of the differences
    in position [m], angle [rad], ``p_x``, ``p_y`` [m] and how many steps differ at all."""
    gen = torch.Generator().manual_seed(seed)
    g = QUICK_GRID
    s = g.state.values(g.state.random_indices(n, gen))
    a = g.action.values(g.action.random_indices(n, gen))
    s[:, 3] = params.x_touch
    s[:, :2] = torch.rand(n, 2, generator=gen, dtype=torch.float64) - 0.5
    if move == MOVES[0]:
        s[:, 2] = 0.0
    elif move == MOVES[1]:
        s[:, 2] = torch.randint(-1, 3, (n,), generator=gen).double() * (math.pi / 2)
    else:
        s[:, 2] = (torch.rand(n, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi
    direct = MujocoStep(params)(s, a)
    memo = InvariantMujocoStep(params)(s, a)
    dpos = torch.hypot(direct[:, 0] - memo[:, 0], direct[:, 1] - memo[:, 1])
    dth = (torch.remainder(direct[:, 2] - memo[:, 2] + math.pi, 2 * math.pi) - math.pi).abs()
    dpx, dpy = (direct[:, 3] - memo[:, 3]).abs(), (direct[:, 4] - memo[:, 4]).abs()
    moved = torch.hypot(direct[:, 0] - s[:, 0], direct[:, 1] - s[:, 1])
    worst = torch.stack([dpos, dth, dpx, dpy], 1).max(1).values

    def stats(x: torch.Tensor) -> dict:
        return {"max": x.max().item(), "p99": x.quantile(0.99).item(),
                "median": x.median().item()}  # fmt: skip

    return {"move": move, "states": n, "moved_median_m": moved.median().item(),
            "differ_1e-9": int((worst > 1e-9).sum()), "differ_1e-4": int((worst > 1e-4).sum()),
            "position_m": stats(dpos), "angle_rad": stats(dth), "p_x_m": stats(dpx),
            "p_y_m": stats(dpy)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=int, default=3000)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    torch.set_num_threads(1)
    rows = [deviations(a.states, m, seed=i) for i, m in enumerate(MOVES)]
    print("| moves | touching states | steps that differ (> 1e-9) | differ by > 1e-4 | position "
          "max / p99 (mm) | angle max / p99 (rad) | p_x max (mm) | p_y max / p99 (mm) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        n = r["states"]
        print(f"| {r['move']} | {n} | {r['differ_1e-9']} ({r['differ_1e-9'] / n:.1%}) | "
              f"{r['differ_1e-4']} ({r['differ_1e-4'] / n:.1%}) | "
              f"{1e3 * r['position_m']['max']:.3g} / {1e3 * r['position_m']['p99']:.3g} | "
              f"{r['angle_rad']['max']:.3g} / {r['angle_rad']['p99']:.3g} | "
              f"{1e3 * r['p_x_m']['max']:.3g} | "
              f"{1e3 * r['p_y_m']['max']:.3g} / {1e3 * r['p_y_m']['p99']:.3g} |")
    if a.out:
        atomic_write_text(json.dumps(rows, indent=1), a.out)


if __name__ == "__main__":
    main()
