"""Batched SB3 ``VecEnv`` over ttdp's pushing dynamics.

Built by :func:`ttdp.sim.rl_envs.make_vec_env`.

All ``num_envs`` episodes step as one ``(N, 6)`` torch batch (no Python loop over envs except
to build SB3's per-env ``infos`` list); finished episodes reset in place from the initial-state
distribution. Imports stable-baselines3 at module level: import it only through
:mod:`ttdp.sim.rl_envs`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv

from .._validate import check_int
from ..systems.pusher_slider.dynamics import step
from ..systems.pusher_slider.params import PusherSliderParams
from ..systems.pusher_slider.reward import reward
from ._rl_gym import action_space, observation_space
from .initial_states import sample_initial_states
from .metrics import PRIMARY, in_domain, in_tolerance
from .rl import ActionCodec, GridActions, OnExit, observe

__all__ = ["TorchVecEnv"]


class TorchVecEnv(VecEnv):
    """``num_envs`` pushing episodes as one torch batch (float64 states on the CPU).

    Same task as :class:`~ttdp.sim._rl_gym.PushingRLEnv` (reward ``dt R``, 50 s episodes, exit
    per ``on_exit``); ``infos`` of a finished episode carry ``terminal_observation``,
    ``TimeLimit.truncated``, ``episode`` (``r``: return, ``l``: length), ``is_success``
    (final state in the primary set) and ``left_domain``.

    Args:
        codec: action encoding.
        num_envs: batch size.
        params: model parameters.
        init_set: ``"central"`` or ``"full"`` initial states.
        on_exit: ``"bootstrap"`` or ``"terminate"`` (see :mod:`ttdp.sim.rl`).
        seconds: episode length [s].
    """

    render_mode = None

    def __init__(
        self,
        codec: ActionCodec,
        num_envs: int,
        params: PusherSliderParams,
        *,
        init_set: str = "full",
        on_exit: OnExit = "bootstrap",
        seconds: float = 50.0,
    ) -> None:
        check_int("num_envs", num_envs, minimum=1)
        if on_exit not in ("bootstrap", "terminate"):
            raise ValueError(
                f"argument 'on_exit': expected 'bootstrap' or 'terminate', got {on_exit!r}"
            )
        if init_set not in ("central", "full"):
            raise ValueError(f"argument 'init_set': expected 'central' or 'full', got {init_set!r}")
        super().__init__(num_envs, observation_space(), action_space(codec))
        self.codec, self.params, self.init_set, self.on_exit = codec, params, init_set, on_exit
        self.max_steps = int(round(seconds / params.dt))
        self._gen = torch.Generator().manual_seed(int(np.random.randint(0, 2**31 - 1)))
        self.states = torch.zeros(num_envs, 6, dtype=torch.float64)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        self.returns = torch.zeros(num_envs, dtype=torch.float64)
        self._actions: np.ndarray | None = None

    # ----- VecEnv API ----------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the batch's initial-state generator (takes effect at the next :meth:`reset`)."""
        seeds = super().seed(seed)
        self._gen.manual_seed(int(seeds[0]))
        return seeds

    def _draw(self, n: int) -> torch.Tensor:
        return sample_initial_states(n, self.init_set, generator=self._gen, params=self.params)

    def _obs(self, states: torch.Tensor) -> np.ndarray:
        return observe(states, self.params, validate=False).to(torch.float32).numpy()

    def reset(self) -> np.ndarray:
        """New episodes in every env; returns ``(num_envs, OBS_DIM)`` float32."""
        self.states = self._draw(self.num_envs)
        self.t.zero_()
        self.returns.zero_()
        self._reset_seeds()
        self._reset_options()
        return self._obs(self.states)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions: ``(num_envs, 3)`` float (Box) or ``(num_envs,)`` int (grid)."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One ``dt`` for all envs; finished envs are reset (SB3 convention)."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        a = torch.as_tensor(self._actions)
        self._actions = None
        if isinstance(self.codec, GridActions):
            u = self.codec.decode(a.reshape(-1))
        else:
            u = self.codec.decode(a.reshape(-1, 3).to(torch.float64))
        x = self.states
        r = reward(x, u, self.params, validate=False) * self.params.dt
        nxt = step(x, u, self.params, validate=False)
        self.t += 1
        self.returns += r
        left = ~in_domain(nxt, self.params)
        timeout = self.t >= self.max_steps
        done = left | timeout
        obs = self._obs(nxt)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if bool(done.any()):
            idx = done.nonzero().flatten()
            truncated = timeout & ~left if self.on_exit == "terminate" else done
            succ = in_tolerance(nxt, PRIMARY) & ~left
            for i in idx.tolist():
                infos[i] = {
                    "terminal_observation": obs[i].copy(),
                    "TimeLimit.truncated": bool(truncated[i]),
                    "episode": {"r": float(self.returns[i]), "l": int(self.t[i])},
                    "is_success": bool(succ[i]),
                    "left_domain": bool(left[i]),
                }
            nxt = nxt.clone()
            nxt[idx] = self._draw(len(idx))
            obs[idx.numpy()] = self._obs(nxt[idx])
            self.t[idx] = 0
            self.returns[idx] = 0.0
        self.states = nxt
        return obs, r.to(torch.float32).numpy(), done.numpy(), infos

    def close(self) -> None:
        """Nothing to release."""

    def _indices(self, indices: None | int | Iterable[int]) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices: None | int | Iterable[int] = None) -> list[Any]:
        """The attribute of the batch, once per requested env."""
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(
        self, attr_name: str, value: Any, indices: None | int | Iterable[int] = None
    ) -> None:
        """Set an attribute of the whole batch."""
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: None | int | Iterable[int] = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the batch once per requested env."""
        f = getattr(self, method_name)
        return [f(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type, indices: None | int | Iterable[int] = None
    ) -> list[bool]:
        """No gymnasium wrappers: ``False`` per env."""
        return [False] * len(self._indices(indices))
