"""One closed-loop episode simulated in MuJoCo and drawn by MuJoCo (``ttdp simulate --sim
mujoco``): :func:`ttdp.systems.pusher_slider.episode.simulate_episode` with
:class:`ttdp.sim.mujoco.MujocoSimulator` stepping the episode and MuJoCo's renderer drawing it."""

from __future__ import annotations

from typing import Any

from .systems.pusher_slider.episode import PolicyFn, draw_episode, simulate_episode
from .systems.pusher_slider.presets import PusherTrainPreset

__all__ = ["simulate_episode_mujoco"]


def simulate_episode_mujoco(policy: PolicyFn, preset: PusherTrainPreset,
                            init: tuple[float, float, float], **options: Any) -> dict[str, Any]:
    """One episode in MuJoCo from block pose ``init`` (pusher separated on face 0).

    Args:
        policy, preset, init, options: as :func:`~ttdp.systems.pusher_slider.episode.
            simulate_episode` (``weight`` puts the off-centre weight in the MuJoCo model);
            ``gif``/``png`` are drawn by MuJoCo's renderer (headless EGL/OSMesa), or without
            a GL context by matplotlib from the MuJoCo trajectory, and ``"renderer"`` says so.

    Returns:
        Final errors [m, m, rad], success flags, face switches, the files written, the renderer.
    """
    from .sim.mujoco import MujocoSimulator

    return simulate_episode(policy, preset, init, simulator=MujocoSimulator, draw=_draw,
                            label="mujoco", **options)


def _draw(states, params, init, *, png: str | None, gif: str | None) -> dict[str, Any]:
    from .sim.mujoco_render import RenderUnavailable, render_episode

    try:
        out: dict[str, Any] = dict(render_episode(states, params, png=png, gif=gif))
        out["renderer"] = "mujoco"
        return out
    except RenderUnavailable as exc:
        out = {"renderer": f"matplotlib (MuJoCo rendering unavailable: {exc})"}
    out.update(draw_episode(states, params, init, png=png, gif=gif))
    return out
