"""Gymnasium adapter of the pusher-slider (id ``ttdp/PusherSlider-v0``); the only gymnasium import.

A thin wrapper over the pure functions of :mod:`ttdp.systems.pusher_slider`: the dynamics,
reward and initial-state distribution are those of the spec. For many episodes at once use
:func:`ttdp.sim.rollout` or :func:`ttdp.systems.pusher_slider.step` directly.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from ..systems.pusher_slider.dynamics import check_states, step_with_mode
from ..systems.pusher_slider.initial_states import InitialSet, sample_initial_states
from ..systems.pusher_slider.metrics import PRIMARY, SuccessCriterion, in_domain, in_tolerance
from ..systems.pusher_slider.params import PAPER, PusherSliderParams, get_params
from ..systems.pusher_slider.reward import reward
from ..systems.pusher_slider.rollout import episode_steps

__all__ = ["ENV_ID", "PusherSliderEnv", "register_envs"]

ENV_ID = "ttdp/PusherSlider-v0"


class PusherSliderEnv(gym.Env):
    """Planar pushing with a hybrid action ``(v, face)``.

    Observation: ``Box(6)`` float64 ``[s_x, s_y, s_theta, p_x, p_y, c_c]`` in
    ``[m, m, rad, m, m, face]``. Action: ``Tuple(Box(2) [v_n, v_t] in m/s, Discrete(4) c_n)``.
    Reward: the stage reward of ``params.reward`` (not multiplied by ``dt``). Terminates when the
    block leaves the domain (failure) or, if ``terminate_on_success``, when the pose enters the
    success set; truncates after ``max_episode_steps``.

    Args:
        params: model parameters or a preset name (``"paper"``, ``"authors_code"``,
            ``"weighted"``).
        init_set: initial-state distribution, ``"central"`` or ``"full"`` (spec section 8).
        max_episode_steps: episode length; ``None`` means 50 s.
        terminate_on_success: end the episode on entering the success set.
        criterion: the success set.
        render_mode: ``None`` or ``"rgb_array"`` (needs matplotlib).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(
        self,
        params: PusherSliderParams | str = PAPER,
        init_set: InitialSet = "central",
        max_episode_steps: int | None = None,
        terminate_on_success: bool = True,
        criterion: SuccessCriterion = PRIMARY,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        self.params = get_params(params) if isinstance(params, str) else params
        if not isinstance(self.params, PusherSliderParams):
            raise TypeError(
                f"argument 'params': expected PusherSliderParams or a preset name, got {params!r}"
            )
        if init_set not in ("central", "full"):
            raise ValueError(f"argument 'init_set': expected 'central' or 'full', got {init_set!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"argument 'render_mode': expected None or 'rgb_array', got {render_mode!r}"
            )
        p = self.params
        self.init_set = init_set
        self.max_episode_steps = (
            episode_steps(p) if max_episode_steps is None else int(max_episode_steps)
        )
        if self.max_episode_steps < 1:
            raise ValueError(
                f"argument 'max_episode_steps': expected >= 1, got {max_episode_steps}"
            )
        self.terminate_on_success = bool(terminate_on_success)
        self.criterion = criterion
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / p.dt))}
        inf = np.inf
        th = (-np.pi, np.pi) if p.wrap_angle else (-inf, inf)
        px = (p.p_x_min, p.x_touch) if p.snap else (-inf, inf)
        py = (-p.half_side, p.half_side) if p.clip_py else (-inf, inf)
        # the block centre can sit up to one step outside its domain on the terminal step;
        # one step moves it by far less than 10 dt |v|max (|Q| <= 1, cone slopes ~ 1)
        vmax = float(np.hypot(max(map(abs, p.v_n_bounds)), max(map(abs, p.v_t_bounds))))
        m = max(0.05, 10.0 * p.dt * vmax)
        (x0, x1), (y0, y1) = p.s_x_bounds, p.s_y_bounds
        self.observation_space = spaces.Box(
            low=np.array([x0 - m, y0 - m, th[0], px[0], py[0], 0.0]),
            high=np.array([x1 + m, y1 + m, th[1], px[1], py[1], 3.0]),
            dtype=np.float64,
        )
        self.action_space = spaces.Tuple(
            (
                spaces.Box(
                    low=np.array([p.v_n_bounds[0], p.v_t_bounds[0]]),
                    high=np.array([p.v_n_bounds[1], p.v_t_bounds[1]]),
                    dtype=np.float64,
                ),
                spaces.Discrete(4),
            )
        )
        self._state = torch.zeros(1, 6, dtype=torch.float64)
        self._t = 0

    # ----- gymnasium API -------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options={"state": array (6,)}`` sets the initial state."""
        super().reset(seed=seed)
        if options and "state" in options:
            x = torch.as_tensor(np.asarray(options["state"], dtype=np.float64)).reshape(1, 6)
        else:
            g = torch.Generator().manual_seed(int(self.np_random.integers(0, 2**62)))
            x = sample_initial_states(1, self.init_set, generator=g, params=self.params)
        self._state = check_states(x).clone()
        self._t = 0
        return self._obs(), {"t": 0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action = (array [v_n, v_t], face)`` for one ``dt``."""
        vel, face = action
        vel = np.asarray(vel, dtype=np.float64).reshape(-1)
        if vel.shape != (2,) or not np.all(np.isfinite(vel)):
            raise ValueError(
                f"argument 'action': expected ([v_n, v_t], face) with finite speeds, got {action!r}"
            )
        f = int(face)
        if not 0 <= f <= 3:
            raise ValueError(f"argument 'action': face must be in 0..3, got {face!r}")
        lo, hi = self.action_space[0].low, self.action_space[0].high
        vel = np.clip(vel, lo, hi)
        u = torch.tensor([[vel[0], vel[1], float(f)]], dtype=torch.float64)
        x = self._state
        r = float(reward(x, u, self.params)[0])
        nxt, m = step_with_mode(x, u, self.params)
        self._state = nxt
        self._t += 1
        left = not bool(in_domain(nxt, self.params)[0])
        success = bool(in_tolerance(nxt, self.criterion)[0]) and not left
        terminated = left or (self.terminate_on_success and success)
        truncated = (not terminated) and self._t >= self.max_episode_steps
        info = {"t": self._t, "mode": int(m[0]), "success": success, "left_domain": left}
        return self._obs(), r, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3)`` uint8 picture of the scene when ``render_mode == "rgb_array"``."""
        if self.render_mode is None:
            return None
        from ..viz.draw import render_rgb

        return render_rgb(self._state[0], self.params)

    # ----- helpers -------------------------------------------------------------------------
    @property
    def state(self) -> torch.Tensor:
        """Current state ``(6,)`` float64 (a copy)."""
        return self._state[0].clone()

    def _obs(self) -> np.ndarray:
        return self._state[0].numpy().astype(np.float64).copy()


def register_envs() -> None:
    """Register ``ttdp/PusherSlider-v0`` with gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="ttdp.sim.env:PusherSliderEnv")


register_envs()
