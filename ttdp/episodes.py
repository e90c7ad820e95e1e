"""One closed-loop pushing episode: start state, rollout, summary, optional PNG / GIF.

Shared by ``ttdp simulate`` (:func:`simulate_episode`), the experiments
(:mod:`ttdp.experiments`) and the MuJoCo episode (:mod:`ttdp.mujoco_runs`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch

from .presets import PusherTrainPreset
from .sim import PAPER_DISTURBANCE, paper_initial_state, rollout
from .sim.rollout import RolloutResult, episode_steps
from .systems.angles import wrap_angle
from .systems.pusher_slider import with_load

__all__ = [
    "PolicyFn",
    "start_state",
    "episode_summary",
    "episode_states",
    "faces_around_disturbance",
    "simulate_episode",
]

PolicyFn = Callable[[torch.Tensor], torch.Tensor]


def start_state(pose: tuple[float, float, float], params) -> torch.Tensor:
    """``(1, 6)`` state: the block at ``pose`` (x [m], y [m], theta [rad]), the pusher
    separated on face 0 as in :func:`~ttdp.sim.paper_initial_state`."""
    x = paper_initial_state(params).clone()
    x[0, :3] = torch.tensor(pose, dtype=x.dtype)
    return x


def episode_summary(res: RolloutResult, i: int = 0) -> dict[str, Any]:
    """Final errors [m, m, rad] (theta wrapped), success flags, switches and entry time of
    episode ``i`` of ``res``."""
    f = res.final_states[i]
    th = float(wrap_angle(f[2]))
    out = {
        "x_err": float(f[0]),
        "y_err": float(f[1]),
        "theta_err": th,
        "success": bool(res.metrics.success[i]),
        "strict_success": bool(res.metrics.strict_success[i]),
        "left_domain": bool(res.left_domain[i]),
        "switches": int(res.switches[i]),
        "entry_time": float(res.metrics.entry_time[i]),
    }
    if res.disturbed_step is not None and int(res.disturbed_step[i]) >= 0:
        out["disturbed_step"] = int(res.disturbed_step[i])
    return out


def episode_states(res: RolloutResult, i: int = 0) -> torch.Tensor:
    """``(T + 1, 6)`` states of episode ``i`` up to its exit step (all steps if it stayed)."""
    n = int(res.exit_step[i]) if int(res.exit_step[i]) >= 0 else res.n_steps
    return res.states[: n + 1, i]


def faces_around_disturbance(res: RolloutResult, i: int = 0) -> dict[str, Any]:
    """Face used in the steps before and after the disturbance (``c_n`` of the actions)."""
    k = int(res.disturbed_step[i])
    if k < 0 or res.actions is None:
        return {"face_before": None, "face_after": None, "changed_face": None}
    acts = res.actions[:, i, 2]
    before = int(acts[max(k - 1, 0)])
    after_acts = acts[k : k + 40]
    changed = after_acts[after_acts != before]
    after = int(changed[0]) if changed.numel() else before
    return {"face_before": before, "face_after": after, "changed_face": after != before}


def simulate_episode(
    policy: PolicyFn,
    preset: PusherTrainPreset,
    init: tuple[float, float, float],
    *,
    weight: bool = False,
    disturb: bool = False,
    seconds: float = 50.0,
    gif: str | None = None,
    png: str | None = None,
) -> dict[str, Any]:
    """One closed-loop episode from block pose ``init`` (pusher separated on face 0).

    Args:
        policy: ``(N, 6) -> (N, 3)``.
        preset: training preset (nominal model).
        init: ``(x [m], y [m], theta [rad])``.
        weight: evaluate on the model with the off-centre weight (spec 7b).
        disturb: apply the mid-run disturbance (spec 7c).
        seconds: episode length [s].
        gif: write an animation there. png: write a trajectory figure there.

    Returns:
        Final errors [m, m, rad], success flags, face switches, the files written.
    """
    if len(init) != 3 or not all(math.isfinite(float(v)) for v in init):
        raise ValueError(
            f"argument 'init': expected three finite numbers (x, y, theta), got {init}"
        )
    params = with_load(preset.params) if weight else preset.params
    lo, hi = params.s_x_bounds
    if not (lo <= init[0] <= hi and params.s_y_bounds[0] <= init[1] <= params.s_y_bounds[1]):
        raise ValueError(f"argument 'init': block position {init[:2]} is outside the domain")
    res = rollout(policy, start_state(init, params), params, episode_steps(params, seconds),
                  record=True, disturbance=PAPER_DISTURBANCE if disturb else None)
    out = episode_summary(res)
    if disturb:
        out.update(faces_around_disturbance(res))
    states = episode_states(res)
    if png:
        from .viz import plot_trajectories

        title = f"start {tuple(round(v, 3) for v in init)}"
        plot_trajectories([states], params, path=png, title=title)
        out["png"] = png
    if gif:
        from .viz import animate_episode

        animate_episode(states, params, gif)
        out["gif"] = gif
    return out
