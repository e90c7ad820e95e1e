"""Gymnasium env ttdp/PusherSlider-v0: env_checker, seeding, termination, truncation, reward."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import ttdp.sim  # noqa: F401  (registers the id)
from ttdp.sim import ENV_ID, PusherSliderEnv
from ttdp.systems.pusher_slider import AUTHORS_CODE, PAPER, reward, step

XT = -0.065


def test_check_env_passes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warnings from the checker either
        check_env(PusherSliderEnv(), skip_render_check=True)
    env = gym.make(ENV_ID, render_mode="rgb_array")
    check_env(env.unwrapped)  # made through the registry: has a spec, so renders are checked
    assert isinstance(env.action_space, gym.spaces.Tuple)
    assert env.observation_space.shape == (6,)


def test_seeded_resets_and_distribution():
    env = PusherSliderEnv(init_set="central")
    a, _ = env.reset(seed=123)
    b, _ = env.reset(seed=123)
    c, _ = env.reset(seed=124)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    obs = np.array([env.reset(seed=s)[0] for s in range(200)])
    assert np.abs(obs[:, :2]).max() <= 0.25 and np.abs(obs[:, 2]).max() <= math.pi / 2
    assert obs[:, 3].min() >= -0.1 and obs[:, 3].max() <= XT
    assert np.abs(obs[:, 4]).max() <= 0.03
    assert set(obs[:, 5].tolist()) == {0.0, 1.0, 2.0, 3.0}
    full = PusherSliderEnv(init_set="full")
    obs = np.array([full.reset(seed=s)[0] for s in range(200)])
    assert np.abs(obs[:, :2]).max() > 0.3 and np.abs(obs[:, 2]).max() > 2.5


def test_step_matches_pure_functions():
    env = PusherSliderEnv()
    x0 = np.array([0.1, -0.2, 0.3, XT, 0.01, 1.0])
    obs, _ = env.reset(seed=0, options={"state": x0})
    np.testing.assert_array_equal(obs, x0)
    obs, r, term, trunc, info = env.step((np.array([0.08, 0.02]), 3))
    xt = torch.tensor(x0[None])
    ut = torch.tensor([[0.08, 0.02, 3.0]], dtype=torch.float64)
    np.testing.assert_array_equal(obs, step(xt, ut, PAPER)[0].numpy())
    assert r == float(reward(xt, ut, PAPER)[0])
    assert not term and not trunc and info["mode"] == 0
    env2 = PusherSliderEnv(params="authors_code")
    env2.reset(options={"state": x0})
    _, r2, *_ = env2.step((np.array([0.08, 0.02]), 3))
    assert r2 == float(reward(xt, ut, AUTHORS_CODE)[0])


def test_termination_and_truncation():
    env = PusherSliderEnv(max_episode_steps=5)
    env.reset(options={"state": [0.4955, 0.0, 0.0, XT, 0.0, 0.0]})
    term = False
    for _ in range(3):
        obs, r, term, trunc, info = env.step((np.array([0.1, 0.0]), 0))
        if term:
            break
    assert term and info["left_domain"] and info["t"] == 2 and obs[0] > 0.5  # 0.4955 + 2 * 0.0025
    assert env.observation_space.contains(obs)
    env.reset(options={"state": [-0.041, 0.0, 0.0, XT, 0.0, 0.0]})
    _, _, term, trunc, info = env.step((np.array([0.1, 0.0]), 0))
    assert not term
    for _ in range(4):
        _, _, term, trunc, info = env.step((np.array([0.1, 0.0]), 0))
        if term:
            break
    assert term and info["success"] and info["t"] == 5  # -0.041 + 0.0025 k >= -0.03: k = 5
    env.reset(options={"state": [0.3, 0.3, 0.0, -0.1, 0.0, 0.0]})
    for _ in range(5):
        _, _, term, trunc, _ = env.step((np.array([0.0, 0.0]), 0))
    assert trunc and not term
    assert PusherSliderEnv().max_episode_steps == 2000


def test_bad_actions_and_args():
    env = PusherSliderEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="face"):
        env.step((np.array([0.1, 0.0]), 4))
    with pytest.raises(ValueError, match="action"):
        env.step((np.array([np.nan, 0.0]), 0))
    with pytest.raises(ValueError, match="init_set"):
        PusherSliderEnv(init_set="edge")
    with pytest.raises(ValueError, match="name"):
        PusherSliderEnv(params="nope")


def test_render_rgb():
    env = PusherSliderEnv(render_mode="rgb_array")
    env.reset(seed=1)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[0] >= 300 and img.std() > 5  # not blank
