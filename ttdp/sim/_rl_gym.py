"""Gymnasium env of the RL task over ``ttdp/PusherSlider-v0``.

Built by :func:`ttdp.sim.rl_envs.make_env`.

Imports gymnasium at module level: import it only through :mod:`ttdp.sim.rl_envs`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from ..systems.pusher_slider.params import PusherSliderParams
from .env import PusherSliderEnv
from .rl import OBS_DIM, ActionCodec, BoxActions, GridActions, OnExit, observe

__all__ = ["PushingRLEnv", "action_space", "observation_space"]


def observation_space() -> spaces.Box:
    """``Box(-1, 1, (OBS_DIM,), float32)`` of :func:`~ttdp.sim.rl.observe`."""
    return spaces.Box(-1.0, 1.0, (OBS_DIM,), dtype=np.float32)


def action_space(codec: ActionCodec) -> spaces.Space:
    """``Box(-1, 1, (3,), float32)`` for :class:`BoxActions`, ``Discrete(n)`` for
    :class:`GridActions`."""
    if isinstance(codec, BoxActions):
        return spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
    if isinstance(codec, GridActions):
        return spaces.Discrete(codec.n)
    raise TypeError(f"argument 'codec': expected BoxActions or GridActions, got {codec!r}")


class PushingRLEnv(gym.Env):
    """The pushing task for SB3: normalised observation, flat action, reward times ``dt``.

    Wraps :class:`~ttdp.sim.env.PusherSliderEnv` (no termination on success: the protocol
    scores the state at 50 s, so an agent must learn to stay). See :mod:`ttdp.sim.rl` for the
    encodings and ``on_exit``. ``info`` carries the raw ``state`` (6,), ``success`` (primary set)
    and ``left_domain``.

    Args:
        codec: action encoding.
        params: model parameters.
        init_set: ``"central"`` or ``"full"`` initial states.
        on_exit: ``"bootstrap"`` (exit reported as truncation) or ``"terminate"``.
        seconds: episode length [s].
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        codec: ActionCodec,
        params: PusherSliderParams,
        *,
        init_set: str = "full",
        on_exit: OnExit = "bootstrap",
        seconds: float = 50.0,
    ) -> None:
        super().__init__()
        if on_exit not in ("bootstrap", "terminate"):
            raise ValueError(
                f"argument 'on_exit': expected 'bootstrap' or 'terminate', got {on_exit!r}"
            )
        steps = int(round(seconds / params.dt))
        self.inner = PusherSliderEnv(params, init_set=init_set, max_episode_steps=steps,
                                     terminate_on_success=False)
        self.codec = codec
        self.params = params
        self.on_exit = on_exit
        self.observation_space = observation_space()
        self.action_space = action_space(codec)

    def _obs(self) -> np.ndarray:
        return observe(self.inner.state[None], self.params)[0].numpy().astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options={"state": array (6,)}`` sets the initial state."""
        super().reset(seed=seed)
        _, info = self.inner.reset(seed=seed, options=options)
        return self._obs(), {**info, "state": self.inner.state.numpy()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One ``dt`` with the decoded action; reward ``dt R(s, a)``."""
        if isinstance(self.codec, GridActions):
            a = torch.as_tensor(np.asarray(action).reshape(1))
        else:
            a = torch.as_tensor(np.asarray(action, dtype=np.float64).reshape(1, 3))
        u = self.codec.decode(a)[0].numpy()
        _, r, terminated, truncated, info = self.inner.step((u[:2], int(u[2])))
        if info["left_domain"] and self.on_exit == "bootstrap":
            # the DP clamps the block into the domain: let the learner bootstrap from there
            terminated, truncated = False, True
        info["state"] = self.inner.state.numpy()
        return self._obs(), float(r) * self.params.dt, terminated, truncated, info
