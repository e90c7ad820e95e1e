"""Success of a trained policy in the quasi-static model and in MuJoCo, side by side.

For each initial-state set and scenario (nominal, the off-centre weight of spec 7b, the mid-run
disturbance of spec 7c) the same seeded starts run in both simulators with the same protocol
(50 s episodes, termination on leaving the domain, primary and strict success). Both simulate
the nominal task (``PAPER``: the world is the same for every preset; a preset trained on other
model parameters, such as ``quick_mujoco_fit``, is evaluated in it, not in its own training
model). Results go to a JSON file, rewritten after every row so that a long run can be read
while it goes::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eval_mujoco.py RUN_DIR --episodes 1000 \\
        --out benchmarks/eval_mujoco.json [--rows full:nominal,central:nominal,...]
    .venv/bin/python benchmarks/eval_mujoco.py --render benchmarks/eval_mujoco.json [more.json]

The second form writes the ``## MuJoCo evaluation`` section of ``benchmarks/RESULTS.md``.
``--kicks`` instead counts the control steps in which MuJoCo throws the block faster than
0.2 m/s (the pusher moves at 0.14 m/s at most), for several pusher servos (``docs/mujoco.md``,
"Kicks")::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/eval_mujoco.py RUN_DIR --kicks \\
        --episodes 200 --seconds 10
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import write_section  # noqa: E402

from ttdp._io import atomic_write_text  # noqa: E402
from ttdp.runs import load_policy  # noqa: E402
from ttdp.sim import PAPER_DISTURBANCE  # noqa: E402
from ttdp.systems.pusher_slider import PAPER, evaluate_policy, with_load  # noqa: E402

ROWS = "full:nominal,central:nominal,full:weight,central:weight,full:disturb,central:disturb"


def _simulator(sim: str, params):
    if sim == "model":
        return None
    from ttdp.sim.mujoco import MujocoSimulator

    return MujocoSimulator(params)


#: (label, MujocoConfig changes) of the ``--kicks`` table
SERVOS = [
    ("velocity 2000 N s/m", {"pusher_kv": 2000.0, "pusher_kp": None}),
    ("velocity 1000 N s/m", {"pusher_kv": 1000.0, "pusher_kp": None}),
    ("velocity 500 N s/m", {"pusher_kv": 500.0, "pusher_kp": None}),
    ("velocity 200 N s/m + integral 5000 N/m (default)", {}),
]


def kicks(policy, episodes: int, seconds: float) -> list[dict]:
    """Per servo: episodes with a kick, kick steps and the top block speed [m/s] over
    ``episodes`` full-domain starts of ``seconds`` each (nominal world)."""
    from dataclasses import replace

    from ttdp.sim.mujoco import MujocoSimulator
    from ttdp.sim.mujoco_model import DEFAULT_CONFIG
    from ttdp.systems.pusher_slider.initial_states import initial_states
    from ttdp.systems.pusher_slider.rollout import rollout

    x0 = initial_states("full", n=episodes, params=PAPER)
    out = []
    for label, changes in SERVOS:
        sim = MujocoSimulator(PAPER, replace(DEFAULT_CONFIG, **changes))
        res = rollout(policy, x0, PAPER, n_steps=int(round(seconds / PAPER.dt)), record=True,
                      compute_reward=False, simulator=sim)  # fmt: skip
        speed = (res.states[1:, :, :2] - res.states[:-1, :, :2]).norm(dim=2) / PAPER.dt
        kick = speed > 0.2
        out.append({"servo": label, "episodes_kicked": int(kick.any(0).sum()),
                    "kick_steps": int(kick.sum()), "top_speed": float(speed.max())})
        print(f"{label:50s} episodes with a kick {out[-1]['episodes_kicked']:4d}  kick steps "
              f"{out[-1]['kick_steps']:5d}  top speed {out[-1]['top_speed']:.2f} m/s", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", default=None, help="run directory")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "eval_mujoco.json"))
    ap.add_argument("--rows", default=ROWS, help="comma-separated SET:SCENARIO")
    ap.add_argument("--sims", default="model,mujoco")
    ap.add_argument("--render", nargs="+", metavar="JSON", default=None,
                    help="only write the '## MuJoCo evaluation' section of RESULTS.md from "
                         "these result files (this script's, or `ttdp evaluate --json`)")
    ap.add_argument("--note", default="", help="with --render: a remark on the policy")
    ap.add_argument("--kicks", action="store_true", help="count kicks per pusher servo")
    ap.add_argument("--seconds", type=float, default=10.0, help="with --kicks: episode length")
    args = ap.parse_args(argv)
    if args.render:
        res = [json.loads(Path(f).read_text()) for f in args.render]
        write_section(SECTION, render(res, f" ({args.note})" if args.note else ""))
        return 0
    if args.run is None:
        ap.error("a run directory is needed unless --render is given")
    torch.set_num_threads(1)
    policy, run = load_policy(args.run)
    if args.kicks:
        res = kicks(policy, args.episodes, args.seconds)
        atomic_write_text(json.dumps({"run": str(run.path), "kicks": res}, indent=1) + "\n",
                          args.out)
        return 0
    out = {"run": str(run.path), "preset": run.preset.name, "episodes": args.episodes,
           "rows": []}  # fmt: skip
    for row in args.rows.split(","):
        which, scen = row.split(":")
        params = with_load(PAPER) if scen == "weight" else PAPER
        dist = PAPER_DISTURBANCE if scen == "disturb" else None
        for sim in args.sims.split(","):
            t0 = time.perf_counter()
            res = evaluate_policy(policy, run.preset, episodes=args.episodes, which=which,
                                  params=params, disturbance=dist,
                                  simulator=_simulator(sim, params))  # fmt: skip
            m = res.metrics.as_dict()
            rec = {"set": which, "scenario": scen, "sim": sim, **m,
                   "seconds": time.perf_counter() - t0}  # fmt: skip
            out["rows"].append(rec)
            atomic_write_text(json.dumps(out, indent=1) + "\n", args.out)
            print(f"{which:8s} {scen:8s} {sim:7s} success {100 * m['success_rate']:5.1f}%  "
                  f"strict {100 * m['strict_success_rate']:5.1f}%  left "
                  f"{100 * m['left_domain_rate']:4.1f}%  ({rec['seconds']:.0f} s)", flush=True)
    return 0


SECTION = "## MuJoCo evaluation"


def render(results: list[dict], note: str = "") -> str:
    """The RESULTS.md section: one row per (set, scenario, simulator, episodes)."""
    rows = []
    for r in results:
        if "rows" in r:
            rows += [{**x, "episodes": r["episodes"], "preset": r["preset"]} for x in r["rows"]]
        else:  # one `ttdp evaluate --json` object
            rows.append({**r, "scenario": "nominal", "episodes": r["n"]})
    load = os.getloadavg()[0]
    out = [
        "Closed-loop success of one policy in the quasi-static model (`model`) and in MuJoCo "
        "(`ttdp.sim.mujoco`), same seeded starts and protocol (50 s, termination on leaving "
        "the domain). `weight`: 3x the block mass at d = (2, 0) cm (spec 7b), in both "
        "simulators; `disturb`: the mid-run push of spec 7c. Policy: a run of the preset in the "
        f"first column{note}. Commands: "
        "`ttdp --threads 1 evaluate RUN --episodes 1000 --set SET --sim mujoco --json` and "
        "`benchmarks/eval_mujoco.py RUN --episodes N`.",
        "",
        "| policy | set | scenario | simulator | episodes | primary success | strict success | "
        "left domain | median position error (cm) | median angle error (rad) | wall time (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for x in rows:
        out.append(
            f"| {x.get('preset', '?')} | {x['set']} | {x['scenario']} | {x['sim']} | "
            f"{x['episodes']} | "
            f"{100 * x['success_rate']:.1f} % | {100 * x['strict_success_rate']:.1f} % | "
            f"{100 * x['left_domain_rate']:.1f} % | {100 * x['position_error_median']:.2f} | "
            f"{x['theta_error_median']:.3f} | {x['seconds']:.0f} |"
        )
    out += ["", f"Wall times on the 2-core machine shared with other jobs (load average "
            f"{load:.0f} when this section was written), one thread each."]  # fmt: skip
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
