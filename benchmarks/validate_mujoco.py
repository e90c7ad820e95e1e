"""Open-loop pushes in the quasi-static model and in MuJoCo, and a fit of (c, mu_p) to MuJoCo.

Writes ``docs/mujoco_validation.md`` (tables) and ``benchmarks/validate_mujoco.json`` (numbers)::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/validate_mujoco.py

Each case is a constant command held for 40 control steps (0.025 s each, 1 s) from a block at
the origin; the face-switch case pushes on face 0, then on face 1. Agreement is the final
position difference and angle difference, and the ratio of the block's rotation.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ttdp._io import atomic_write_text  # noqa: E402
from ttdp.sim.mujoco import open_loop  # noqa: E402
from ttdp.sim.mujoco_model import MujocoConfig, support_c  # noqa: E402
from ttdp.systems.pusher_slider import PAPER, step, stick_threshold, with_load  # noqa: E402

F64 = torch.float64
XT = PAPER.x_touch


def cases():
    """``(name, params, x0 (6,), actions (T, 3))``: the validation pushes."""
    def const(u, n):
        return torch.tensor(u, dtype=F64).expand(n, 3).clone()

    sw = torch.cat([const([0.05, 0.0, 0.0], 20), const([0.05, 0.0, 1.0], 20)])
    w = with_load(PAPER)
    wy = with_load(PAPER, offset=(0.0, 0.02))
    return [
        ("straight (centre, face 0)", PAPER, [0, 0, 0, XT, 0.0, 0], const([0.05, 0, 0], 40)),
        ("straight at 0.1 m/s", PAPER, [0, 0, 0, XT, 0.0, 0], const([0.1, 0, 0], 40)),
        ("off-centre p_y = 2 cm (sticks)", PAPER, [0, 0, 0, XT, 0.02, 0], const([0.05, 0, 0], 40)),
        ("off-centre p_y = -1 cm, face 3", PAPER, [0, 0, 0, XT, -0.01, 3],
         const([0.05, 0, 3], 40)),
        ("off-centre p_y = 4 cm (slides)", PAPER, [0, 0, 0, XT, 0.04, 0], const([0.05, 0, 0], 40)),
        ("tangential inside the cone", PAPER, [0, 0, 0, XT, 0.0, 0], const([0.05, 0.01, 0], 40)),
        ("sliding up (v_t = v_n)", PAPER, [0, 0, 0, XT, -0.03, 0], const([0.05, 0.05, 0], 40)),
        ("sliding down (v_t = -v_n)", PAPER, [0, 0, 0, XT, 0.03, 0], const([0.05, -0.05, 0], 40)),
        ("rotated block, face 2", PAPER, [0, 0, 0.7, XT, 0.01, 2], const([0.05, 0, 2], 40)),
        ("face switch 0 -> 1", PAPER, [0, 0, 0, XT, 0.01, 0], sw),
        ("weight d = (2, 0) cm, p_y = 1 cm", w, [0, 0, 0, XT, 0.01, 0], const([0.05, 0, 0], 40)),
        ("weight d = (0, 2) cm, centre", wy, [0, 0, 0, XT, 0.0, 0], const([0.05, 0, 0], 40)),
    ]


def model_traj(params, x0: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """``(T+1, N, 6)`` quasi-static trajectories; ``x0 (N, 6)``, ``u (T, N, 3)``."""
    xs = [x0]
    for k in range(u.shape[0]):
        xs.append(step(xs[-1], u[k], params))
    return torch.stack(xs)


def _angle_diff(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a - b + math.pi, 2 * math.pi) - math.pi


def compare(mj: torch.Tensor, qs: torch.Tensor, x0: torch.Tensor) -> dict[str, float]:
    """Final-state agreement of one case (trajectories ``(T+1, 6)``)."""
    dpos = float(torch.linalg.vector_norm(mj[-1, :2] - qs[-1, :2]))
    dth = float(_angle_diff(mj[-1, 2], qs[-1, 2]))
    rot_mj = float(_angle_diff(mj[-1, 2], x0[2]))
    rot_qs = float(_angle_diff(qs[-1, 2], x0[2]))
    travel = float(torch.linalg.vector_norm(qs[-1, :2] - x0[:2]))
    rms = float(torch.linalg.vector_norm(mj[:, :2] - qs[:, :2], dim=1).pow(2).mean().sqrt())
    return {
        "travel_mm": 1e3 * travel,
        "pos_diff_mm": 1e3 * dpos,
        "pos_rms_mm": 1e3 * rms,
        "rot_mujoco_deg": math.degrees(rot_mj),
        "rot_model_deg": math.degrees(rot_qs),
        "angle_diff_deg": math.degrees(dth),
        "rot_ratio": rot_mj / rot_qs if abs(rot_qs) > math.radians(0.5) else float("nan"),
        "p_y_mujoco_mm": 1e3 * float(mj[-1, 4]),
        "p_y_model_mm": 1e3 * float(qs[-1, 4]),
    }


def fit(runs, c_grid, mu_grid, angle_scale: float) -> tuple[float, float, float]:
    """Least squares over all steps of the unweighted cases (all ``T`` steps long): ``sum
    ||dpos||^2 + (angle_scale * dtheta)^2``; returns ``(c, mu_p, rms)``."""
    sel = [r for r in runs if not r[1].weighted]
    x0 = torch.stack([r[2] for r in sel])  # (N, 6)
    u = torch.stack([r[3] for r in sel], dim=1)  # (T, N, 3)
    mj = torch.stack([r[4] for r in sel], dim=1)  # (T+1, N, 6)
    best = (math.inf, None, None)
    for c in c_grid:
        for mu in mu_grid:
            try:
                p = replace(PAPER, c_override=float(c), mu_p=float(mu))
            except ValueError:
                continue
            qs = model_traj(p, x0, u)
            e = (mj[..., :2] - qs[..., :2]).pow(2).sum(-1) + (
                angle_scale * _angle_diff(mj[..., 2], qs[..., 2])
            ).pow(2)
            err = float(e.mean())
            if err < best[0]:
                best = (err, float(c), float(mu))
    return best[1], best[2], math.sqrt(best[0])


def _refine(runs, a: float) -> tuple[float, float, float]:
    c, mu, rms = fit(runs, torch.linspace(0.030, 0.066, 13).tolist(),
                     torch.linspace(0.12, 0.48, 13).tolist(), a)  # fmt: skip
    for dc, dmu in ((0.003, 0.03), (0.0006, 0.006)):
        c, mu, rms = fit(runs, torch.linspace(c - dc, c + dc, 7).tolist(),
                         torch.linspace(mu - dmu, mu + dmu, 7).tolist(), a)  # fmt: skip
    return c, mu, rms


def _fmt(v: float, nd: int = 2) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.{nd}f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "mujoco_validation.md"))
    ap.add_argument("--json", default=str(ROOT / "benchmarks" / "validate_mujoco.json"))
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    cfg = MujocoConfig()
    runs, rows = [], []
    for name, params, x0l, u in cases():
        x0 = torch.tensor(x0l, dtype=F64)
        mj = open_loop(x0[None], u[:, None], params, cfg)[:, 0]
        qs = model_traj(params, x0[None], u[:, None])[:, 0]
        r = {"case": name, "seconds": u.shape[0] * params.dt, **compare(mj, qs, x0)}
        rows.append(r)
        runs.append((name, params, x0, u, mj))
    a = PAPER.half_side
    c_f, mu_f, rms_f = _refine(runs, a)
    _, _, rms_nom = fit(runs, [PAPER.c], [PAPER.mu_p], a)
    fitted = replace(PAPER, c_override=c_f, mu_p=mu_f)
    fit_rows = []
    for name, params, x0, u, mj in runs:
        p = replace(params, mu_p=mu_f, c_override=None if params.weighted else c_f)
        qs = model_traj(p, x0[None], u[:, None])[:, 0]
        fit_rows.append({"case": name, "seconds": u.shape[0] * params.dt, **compare(mj, qs, x0)})
    # sensitivity of the off-centre rotation to the support grid and the physics step
    x0 = torch.tensor([0, 0, 0, XT, 0.02, 0], dtype=F64)
    u = torch.tensor([0.05, 0.0, 0.0], dtype=F64).expand(40, 3).clone()
    qs = model_traj(PAPER, x0[None], u[:, None])[:, 0]
    sens = []
    for label, c in (
        ("5 x 5 spheres", replace(cfg, support_grid=5)),
        ("7 x 7 spheres (default)", cfg),
        ("10 x 10 spheres", replace(cfg, support_grid=10)),
        ("7 x 7, physics step 1 ms", replace(cfg, max_timestep=0.001, timeconst=0.004)),
        ("7 x 7, contact timeconst 2 ms", replace(cfg, max_timestep=0.001, timeconst=0.002)),
        ("7 x 7, noslip 10 iterations", replace(cfg, noslip_iterations=10)),
    ):
        mj = open_loop(x0[None], u[:, None], PAPER, c)[:, 0]
        cmp = compare(mj, qs, x0)
        sens.append({"variant": label, "grid_c_mm": 1e3 * support_c(a, c.support_grid),
                     "rot_ratio": cmp["rot_ratio"], "pos_diff_mm": cmp["pos_diff_mm"]})
    res = {
        "config": {k: getattr(cfg, k) for k in cfg.__dataclass_fields__},
        "model": {"c": PAPER.c, "mu_p": PAPER.mu_p, "stick_threshold": stick_threshold(PAPER)},
        "cases": rows,
        "fit": {"c": c_f, "mu_p": mu_f, "rms_fitted": rms_f, "rms_nominal": rms_nom,
                "stick_threshold_fitted": stick_threshold(fitted), "angle_scale_m": a},
        "fitted_cases": fit_rows,
        "sensitivity": sens,
        "seconds": time.perf_counter() - t0,
    }
    atomic_write_text(json.dumps(res, indent=1) + "\n", args.json)
    atomic_write_text(render(res), args.out)
    print(render(res))
    return 0


def _case_table(rows) -> list[str]:
    out = [
        "| case | push (s) | travel (mm) | position diff (mm) | rms over the push (mm) | "
        "rotation MuJoCo (deg) | rotation model (deg) | angle diff (deg) | rotation ratio | "
        "final p_y MuJoCo / model (mm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['case']} | {_fmt(r.get('seconds', float('nan')))} | {_fmt(r['travel_mm'], 1)} "
            f"| {_fmt(r['pos_diff_mm'])} | {_fmt(r['pos_rms_mm'])} | {_fmt(r['rot_mujoco_deg'])} "
            f"| {_fmt(r['rot_model_deg'])} | {_fmt(r['angle_diff_deg'])} | "
            f"{_fmt(r['rot_ratio'])} | {_fmt(r['p_y_mujoco_mm'], 1)} / "
            f"{_fmt(r['p_y_model_mm'], 1)} |"
        )
    return out


def render(res: dict) -> str:
    """The validation report (Markdown)."""
    f, m, cfg = res["fit"], res["model"], res["config"]
    lines = [
        "# MuJoCo cross-check of the quasi-static pushing model",
        "",
        "Generated by `benchmarks/validate_mujoco.py` (numbers also in "
        "`benchmarks/validate_mujoco.json`); do not edit by hand.",
        "",
        "## The MuJoCo model",
        "",
        "`ttdp.sim.mujoco_model.build_mjcf` builds the task from `PusherSliderParams`:",
        "",
        f"- The block ({2 * 60} mm square, {1e3 * cfg['block_height']:.0f} mm high, "
        f"{cfg['block_mass']} kg) is a free body. Its box touches only the pusher; it stands on "
        f"a {cfg['support_grid']} x {cfg['support_grid']} grid of {1e3 * cfg['sphere_radius']} mm "
        "spheres at the cell centres of its base. MuJoCo's plane-box collision keeps at most "
        "four corner contacts, which would put the support friction at the corners (an "
        "effective limit-surface length a*sqrt(2) = 85 mm instead of 45.9 mm).",
        "- Contacts are explicit pairs with `condim=3`: spheres-floor with mu_g = 0.35, "
        "pusher-box with mu_p = 0.3; elliptic friction cones, impratio "
        f"{cfg['impratio']}, Newton solver, solref ({cfg['timeconst']} s, {cfg['dampratio']}), "
        f"solimp {tuple(cfg['solimp'])}.",
        f"- Physics step: 0.025 s / 13 = 1.92 ms (the largest whole fraction of the control "
        f"step not above {1e3 * cfg['max_timestep']:.0f} ms), integrator `implicitfast`.",
        f"- The pusher is a 5 mm-radius cylinder at {1e3 * cfg['pusher_height']:.0f} mm height "
        f"on two slide joints, driven by velocity actuators (kv = {cfg['pusher_kv']:.0f} N s/m, "
        f"mass {cfg['pusher_mass']} kg) with integral action (an `intvelocity` actuator per "
        f"axis, kp = {cfg['pusher_kp']:.0f} N/m: no speed error under load, a position lag of "
        "F / kp); the commanded world velocity is "
        "R(theta + beta_k) (v_n, v_t), held over the control step. A face switch moves it to "
        f"the new face with the same face-frame coordinates, {1e3 * cfg['switch_clearance']} mm "
        "off the face.",
        "- The weighted block carries a box of 3x the block mass at the load offset d on its "
        "top face; MuJoCo's soft contacts load the support spheres roughly linearly, like the "
        "planar pressure of the weighted model.",
        "",
        "## Open-loop pushes",
        "",
        f"Quasi-static model with its own c = {1e3 * m['c']:.2f} mm and mu_p = {m['mu_p']} "
        f"(a pure normal push sticks for |p_y| <= {1e3 * m['stick_threshold']:.1f} mm). The "
        "block starts at the origin; each case holds one command. Rotation ratio = MuJoCo "
        "rotation / model rotation (shown when the model turns by more than 0.5 deg).",
        "",
        *_case_table(res["cases"]),
        "",
        "## Best-fitting model parameters",
        "",
        f"A grid search over c and mu_p of the quasi-static model against the MuJoCo "
        f"trajectories of the unweighted cases (least squares over every control step of "
        f"position error plus {1e3 * f['angle_scale_m']:.0f} mm x angle error) gives "
        f"**c = {1e3 * f['c']:.2f} mm, mu_p = {f['mu_p']:.3f}** (the model's values: "
        f"{1e3 * m['c']:.2f} mm, {m['mu_p']}); rms error {1e3 * f['rms_fitted']:.2f} mm against "
        f"{1e3 * f['rms_nominal']:.2f} mm with the nominal values. With the fitted values a "
        f"pure normal push sticks for |p_y| <= {1e3 * f['stick_threshold_fitted']:.1f} mm.",
        "",
        "The same cases with the fitted parameters (weighted cases: fitted mu_p, c from the "
        "load):",
        "",
        *_case_table(res["fitted_cases"]),
        "",
        "## Sensitivity to the MuJoCo modelling choices",
        "",
        "Off-centre push (p_y = 2 cm, 0.05 m/s, 1 s) against the nominal model:",
        "",
        "| variant | mean distance of the support points (mm) | rotation ratio | "
        "position diff (mm) |",
        "|---|---|---|---|",
    ]
    for s in res["sensitivity"]:
        lines.append(
            f"| {s['variant']} | {_fmt(s['grid_c_mm'])} | {_fmt(s['rot_ratio'])} | "
            f"{_fmt(s['pos_diff_mm'])} |"
        )
    lines += [
        "",
        "## Reading the numbers",
        "",
        "- Centre pushes agree to a fraction of a millimetre over 5-10 cm of travel; the "
        "residual is the soft contact and the velocity actuator's lag.",
        "- Off-centre pushes turn the block faster in MuJoCo than the ellipsoidal limit "
        "surface predicts: 17-35 % for the sticking pushes, about 10 % for the one that "
        "slides, and MuJoCo's pusher creeps toward the face centre (final p_y) where the model "
        "sticks. The position error stays within about 3 mm over 1 s of pushing.",
        "- The best (c, mu_p) mostly fix the sliding cases (a lower mu_p); they cannot fix the "
        "rotation rate of sticking pushes, which suggests that the shape of the limit surface "
        "differs, not only its size: the ellipsoid approximates the limit surface of a "
        "uniformly supported square, which MuJoCo's point supports follow more closely.",
        "- The gap does not come from the MuJoCo discretisation: the rotation ratio changes by "
        "a few percent between 5 x 5 and 10 x 10 spheres, a 1 ms step, a stiffer contact or "
        "noslip iterations.",
        "- The weighted block turns 50-60 % faster than the weighted quasi-static model says "
        "(which adds an approximation: the ellipsoid of a non-uniform pressure). A policy "
        "trained on the nominal model meets both gaps in a closed-loop MuJoCo evaluation.",
        "",
        f"Run time of the script: {res['seconds']:.0f} s.",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
