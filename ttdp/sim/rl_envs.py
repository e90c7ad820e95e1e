"""Env factories of the RL task: one gymnasium env, or an SB3 ``VecEnv`` of many.

Separate from :mod:`ttdp.sim.rl` (the encodings) because the envs import those encodings: the
factories load gymnasium / SB3 (the ``gym`` / ``rl`` extras) only when called.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

from ..systems.pusher_slider.params import PAPER, PusherSliderParams
from .rl import ActionCodec, OnExit

__all__ = ["make_env", "make_vec_env"]


def make_env(
    codec: ActionCodec,
    params: PusherSliderParams = PAPER,
    *,
    init_set: str = "full",
    on_exit: OnExit = "bootstrap",
    seconds: float = 50.0,
) -> Any:
    """A single gymnasium env of the RL task (needs the ``gym`` extra).

    Args:
        codec: action encoding (:class:`BoxActions` or :class:`GridActions`).
        params: model parameters.
        init_set: initial-state distribution, ``"central"`` or ``"full"``.
        on_exit: how leaving the domain is reported (see the module docstring).
        seconds: episode length [s].

    Returns:
        A ``gymnasium.Env`` (a ``PushingRLEnv`` over ``ttdp/PusherSlider-v0``).
    """
    from ._rl_gym import PushingRLEnv

    return PushingRLEnv(codec, params, init_set=init_set, on_exit=on_exit, seconds=seconds)


def make_vec_env(
    codec: ActionCodec,
    n_envs: int,
    params: PusherSliderParams = PAPER,
    *,
    backend: Literal["torch", "dummy", "subproc"] = "torch",
    init_set: str = "full",
    on_exit: OnExit = "bootstrap",
    seconds: float = 50.0,
    seed: int | None = None,
) -> Any:
    """An SB3 ``VecEnv`` of ``n_envs`` episodes (needs the ``rl`` extra).

    ``"torch"``: one batched torch env over ttdp's dynamics (no Python loop over envs);
    ``"dummy"`` / ``"subproc"``: SB3's ``DummyVecEnv`` / ``SubprocVecEnv`` of :func:`make_env`
    (for comparison).
    """
    if backend == "torch":
        from ._rl_vec import TorchVecEnv

        env = TorchVecEnv(codec, n_envs, params, init_set=init_set, on_exit=on_exit,
                          seconds=seconds)
    elif backend in ("dummy", "subproc"):
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

        fns: list[Callable[[], Any]] = [
            lambda: make_env(codec, params, init_set=init_set, on_exit=on_exit, seconds=seconds)
        ] * n_envs
        env = DummyVecEnv(fns) if backend == "dummy" else SubprocVecEnv(fns)
    else:
        raise ValueError(
            f"argument 'backend': expected 'torch', 'dummy' or 'subproc', got {backend!r}"
        )
    if seed is not None:
        env.seed(seed)
    return env
