"""One closed-loop episode simulated in MuJoCo and drawn by MuJoCo (``ttdp simulate --sim
mujoco``); the rollout protocol and the summary are those of :func:`ttdp.episodes.
simulate_episode`, with :class:`ttdp.sim.mujoco.MujocoSimulator` stepping the episode."""

from __future__ import annotations

import math
from typing import Any

from .episodes import (
    PolicyFn,
    episode_states,
    episode_summary,
    faces_around_disturbance,
    start_state,
)
from .presets import PusherTrainPreset
from .sim import PAPER_DISTURBANCE, rollout
from .sim.rollout import episode_steps
from .systems.pusher_slider import with_load

__all__ = ["simulate_episode_mujoco"]


def simulate_episode_mujoco(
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
    """One episode in MuJoCo from block pose ``init`` (pusher separated on face 0).

    Args:
        policy: ``(N, 6) -> (N, 3)``.
        preset: training preset (geometry, friction, ``dt``).
        init: ``(x [m], y [m], theta [rad])``.
        weight: the block carries the off-centre weight (spec 7b) in the MuJoCo model.
        disturb: apply the mid-run disturbance (spec 7c).
        seconds: episode length [s].
        gif, png: files drawn by MuJoCo's renderer (headless EGL/OSMesa); without a GL context
            they are drawn by matplotlib from the MuJoCo trajectory and ``"renderer"`` says so.

    Returns:
        Final errors [m, m, rad], success flags, face switches, the files written, the renderer.
    """
    from .sim.mujoco import MujocoSimulator

    if len(init) != 3 or not all(math.isfinite(float(v)) for v in init):
        raise ValueError(
            f"argument 'init': expected three finite numbers (x, y, theta), got {init}"
        )
    params = with_load(preset.params) if weight else preset.params
    lo, hi = params.s_x_bounds
    if not (lo <= init[0] <= hi and params.s_y_bounds[0] <= init[1] <= params.s_y_bounds[1]):
        raise ValueError(f"argument 'init': block position {init[:2]} is outside the domain")
    res = rollout(policy, start_state(init, params), params, episode_steps(params, seconds),
                  record=True, disturbance=PAPER_DISTURBANCE if disturb else None,
                  simulator=MujocoSimulator(params))  # fmt: skip
    out = episode_summary(res)
    out["sim"] = "mujoco"
    if disturb:
        out.update(faces_around_disturbance(res))
    if gif or png:
        out.update(_draw(episode_states(res), params, png=png, gif=gif))
    return out


def _draw(states, params, *, png: str | None, gif: str | None) -> dict[str, Any]:
    from .sim.mujoco_render import RenderUnavailable, render_episode

    try:
        out: dict[str, Any] = dict(render_episode(states, params, png=png, gif=gif))
        out["renderer"] = "mujoco"
        return out
    except RenderUnavailable as exc:
        out = {"renderer": f"matplotlib (MuJoCo rendering unavailable: {exc})"}
    if png:
        from .viz import plot_trajectories

        plot_trajectories([states], params, path=png, title="MuJoCo trajectory")
        out["png"] = png
    if gif:
        from .viz import animate_episode

        animate_episode(states, params, gif)
        out["gif"] = gif
    return out
