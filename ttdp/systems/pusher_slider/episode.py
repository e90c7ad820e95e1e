"""One closed-loop pushing episode: start state, rollout, summary, optional PNG / GIF.

Shared by ``ttdp simulate`` (:func:`simulate_episode`), the experiments
(:mod:`ttdp.experiments`) and the MuJoCo episode (:mod:`ttdp.mujoco_runs`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch

from ..angles import wrap_angle
from ..task import InitError
from .initial_states import paper_initial_state
from .params import PusherSliderParams, with_load
from .presets import PusherTrainPreset
from .rollout import PAPER_DISTURBANCE, RolloutResult, Simulator, episode_steps, rollout

__all__ = [
    "PolicyFn",
    "start_state",
    "episode_summary",
    "episode_states",
    "faces_around_disturbance",
    "check_start",
    "simulate_episode",
    "draw_episode",
    "summary_line",
]

PolicyFn = Callable[[torch.Tensor], torch.Tensor]
DrawFn = Callable[..., dict[str, Any]]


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


def check_start(init: tuple[float, ...], params: PusherSliderParams) -> None:
    """Raise :class:`~ttdp.systems.task.InitError` unless ``init`` is a block pose
    ``(x [m], y [m], theta [rad])`` of finite numbers with the block inside the domain."""
    if len(init) != 3 or not all(math.isfinite(float(v)) for v in init):
        raise InitError(
            f"argument 'init': expected three finite numbers (x, y, theta), got {list(init)}"
        )
    (xlo, xhi), (ylo, yhi) = params.s_x_bounds, params.s_y_bounds
    if not (xlo <= init[0] <= xhi and ylo <= init[1] <= yhi):
        raise InitError(f"argument --init: block position ({init[0]}, {init[1]}) is outside "
                        f"the domain x in [{xlo}, {xhi}], y in [{ylo}, {yhi}] [m]")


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
    simulator: Callable[[PusherSliderParams], Simulator] | None = None,
    draw: DrawFn | None = None,
    label: str | None = None,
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
        simulator: ``params -> Simulator`` that steps the episode (default: the model), e.g.
            :class:`ttdp.sim.mujoco.MujocoSimulator`.
        draw: ``(states (T + 1, 6), params, init, png=, gif=) -> dict`` of files written
            (default :func:`draw_episode`).
        label: recorded as ``"sim"`` in the result (e.g. ``"mujoco"``).

    Returns:
        Final errors [m, m, rad], success flags, face switches, the files written and a
        one-line ``summary``.

    Raises:
        InitError: ``init`` is not three finite numbers, or the block is outside the domain.
    """
    params = with_load(preset.params) if weight else preset.params
    check_start(init, params)
    res = rollout(policy, start_state(init, params), params, episode_steps(params, seconds),
                  record=True, disturbance=PAPER_DISTURBANCE if disturb else None,
                  simulator=simulator(params) if simulator is not None else None)
    out = episode_summary(res)
    if label is not None:
        out["sim"] = label
    if disturb:
        out.update(faces_around_disturbance(res))
    if png or gif:
        out.update((draw or draw_episode)(episode_states(res), params, init, png=png, gif=gif))
    out["summary"] = summary_line(out)
    return out


def draw_episode(states: torch.Tensor, params: PusherSliderParams, init: tuple[float, ...], *,
                 png: str | None, gif: str | None) -> dict[str, Any]:
    """A trajectory figure (``png``) and an animation (``gif``) of ``(T + 1, 6)`` states, by
    :mod:`ttdp.viz`; returns ``{"png": ..., "gif": ...}`` for the files written."""
    out: dict[str, Any] = {}
    if png:
        from ...viz import plot_trajectories

        title = f"start {tuple(round(v, 3) for v in init)}"
        plot_trajectories([states], params, path=png, title=title)
        out["png"] = png
    if gif:
        from ...viz import animate_episode

        animate_episode(states, params, gif)
        out["gif"] = gif
    return out


def summary_line(out: dict[str, Any]) -> str:
    """One line on an episode of :func:`simulate_episode` (what ``ttdp simulate`` prints)."""
    return (f"final error: x {100 * out['x_err']:.2f} cm, y {100 * out['y_err']:.2f} cm, "
            f"theta {out['theta_err']:.3f} rad; success {out['success']}; face switches "
            f"{out['switches']}")
