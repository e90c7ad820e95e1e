"""RL interface of the pushing task (ttdp/sim/rl.py): encodings, gymnasium env, batched VecEnv,
SB3 policy adapter, and a smoke run of each algorithm (the SB3 parts skip without the rl extra)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch

from ttdp.sim import initial_states, rollout
from ttdp.sim.rl import OBS_DIM, BoxActions, GridActions, observe, sb3_policy
from ttdp.systems.pusher_slider import PAPER, QUICK_GRID, TINY_GRID, reward, step


# ----- encodings (torch only) ---------------------------------------------------------------
def test_observe_matches_hand_computation():
    x = torch.tensor([[0.25, -0.5, 3.0, -0.1, 0.03, 2.0], [-0.6, 0.1, -1.0, -0.065, -0.06, 0.0]],
                     dtype=torch.float64)
    o = observe(x, PAPER)
    assert o.shape == (2, OBS_DIM) and o.dtype == torch.float64
    xt = PAPER.x_touch
    want0 = [0.5, -1.0, math.sin(3.0), math.cos(3.0), -1.0, 0.5, 0, 0, 1, 0]
    # block outside the domain is clamped to the edge; p_x at contact maps to +1
    want1 = [-1.0, 0.2, math.sin(-1.0), math.cos(-1.0),
             2 * (-0.065 + 0.1) / (xt + 0.1) - 1, -1.0, 1, 0, 0, 0]
    torch.testing.assert_close(o, torch.tensor([want0, want1], dtype=torch.float64))
    # (sin, cos): no jump across the angle cut
    a = observe(torch.tensor([[0, 0, math.pi - 1e-9, -0.1, 0, 0]], dtype=torch.float64))
    b = observe(torch.tensor([[0, 0, -math.pi + 1e-9, -0.1, 0, 0]], dtype=torch.float64))
    torch.testing.assert_close(a, b, atol=1e-8, rtol=0)


def test_box_actions_decode_bounds_and_faces():
    c = BoxActions(PAPER)
    a = torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [0.0, 0.0, -0.4], [0.0, 0.0, 0.4],
                      [5.0, -5.0, 0.9]])
    u = c.decode(a)
    (n0, n1), (t0, t1) = PAPER.v_n_bounds, PAPER.v_t_bounds
    torch.testing.assert_close(u[0], torch.tensor([n0, t0, 0.0]))
    torch.testing.assert_close(u[1], torch.tensor([n1, t1, 3.0]))
    assert u[2, 2] == 1 and u[3, 2] == 2  # each face owns a quarter of [-1, 1]
    torch.testing.assert_close(u[4], torch.tensor([n1, t0, 3.0]))  # out of range: clipped
    torch.testing.assert_close(c.decode(c.encode(u[:4].double())), u[:4].double())
    with pytest.raises(ValueError, match="'actions'"):
        c.decode(torch.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        c.decode(torch.full((1, 3), float("nan")))


@pytest.mark.parametrize("grids", [QUICK_GRID, TINY_GRID])
def test_grid_actions_are_the_dp_action_grid(grids):
    c = GridActions(grids.action)
    assert c.n == math.prod(grids.action.shape)
    idx = torch.arange(c.n)
    u = c.decode(idx)
    # independent reference: the Cartesian product of the axis nodes in C order
    ref = torch.cartesian_prod(*[torch.tensor(ax.nodes, dtype=torch.float64)
                                 for ax in grids.action.axes])
    torch.testing.assert_close(u, ref)
    torch.testing.assert_close(c.encode(u), idx)
    with pytest.raises(ValueError, match="'index'"):
        c.decode(torch.tensor([c.n]))
    with pytest.raises(ValueError, match="'grid'"):
        GridActions(grids.state)


class _FixedModel:
    """Stands in for an SB3 model: fixed action per observation row (records what it saw)."""

    def __init__(self, action):
        self.action = np.asarray(action)
        self.seen = []

    def predict(self, obs, deterministic=False):
        assert deterministic and obs.dtype == np.float32
        self.seen.append(obs)
        return np.repeat(self.action[None], len(obs), axis=0), None


def test_sb3_policy_adapter_runs_in_the_protocol_rollout():
    x0 = initial_states("full", 16)
    box = _FixedModel([1.0, 0.0, -1.0])
    res = rollout(sb3_policy(box, BoxActions(PAPER)), x0, PAPER, n_steps=20)
    np.testing.assert_array_equal(box.seen[0], observe(x0).float().numpy())
    acts = res.actions[0]
    torch.testing.assert_close(acts, torch.tensor([[0.1, 0.0, 0.0]] * 16, dtype=torch.float64))
    grid = GridActions(QUICK_GRID.action)
    k = 5 * 44 + 3  # any index
    res = rollout(sb3_policy(_FixedModel(k), grid), x0, PAPER, n_steps=5)
    torch.testing.assert_close(res.actions[0], grid.decode(torch.full((16,), k)))


# ----- gymnasium env ------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["box", "grid"])
def test_env_passes_gymnasium_check_env(kind):
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    from ttdp.sim.rl_envs import make_env

    codec = BoxActions(PAPER) if kind == "box" else GridActions(QUICK_GRID.action)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*render.*")
        check_env(make_env(codec), skip_render_check=True)


def test_env_reward_is_dp_scaled_and_exit_is_bootstrapped():
    pytest.importorskip("gymnasium")
    from ttdp.sim.rl_envs import make_env

    codec = BoxActions(PAPER)
    env = make_env(codec)
    s0 = np.array([0.1, -0.2, 0.3, PAPER.x_touch, 0.01, 0.0])
    obs, _ = env.reset(seed=0, options={"state": s0})
    a = np.array([0.5, -0.2, -1.0], dtype=np.float32)
    obs, r, term, trunc, info = env.step(a)
    x = torch.tensor(s0)[None]
    u = codec.decode(torch.tensor(a[None], dtype=torch.float64))
    assert r == pytest.approx(PAPER.dt * float(reward(x, u, PAPER)[0]), rel=1e-12)
    nxt = step(x, u, PAPER)
    np.testing.assert_allclose(info["state"], nxt[0].numpy())
    np.testing.assert_allclose(obs, observe(nxt)[0].float().numpy())
    assert not term and not trunc
    # a block on the edge pushed outward leaves: truncation (bootstrap) or termination
    edge = np.array([0.499, 0.0, 0.0, PAPER.x_touch, 0.0, 0.0])  # face 0 pushes +x
    push = np.array([1.0, 0.0, -1.0], dtype=np.float32)
    for on_exit, want in (("bootstrap", (False, True)), ("terminate", (True, False))):
        env = make_env(codec, on_exit=on_exit)
        env.reset(seed=0, options={"state": edge})
        for _ in range(5):
            obs, r, term, trunc, info = env.step(push)
            if term or trunc:
                break
        assert info["left_domain"] and (term, trunc) == want
        assert np.all(np.abs(obs) <= 1)
    with pytest.raises(ValueError, match="on_exit"):
        make_env(codec, on_exit="explode")


# ----- SB3 --------------------------------------------------------------------------------
def _sb3():
    return pytest.importorskip("stable_baselines3")


@pytest.mark.parametrize("kind", ["box", "grid"])
def test_env_passes_sb3_check_env(kind):
    _sb3()
    from stable_baselines3.common.env_checker import check_env

    from ttdp.sim.rl_envs import make_env

    codec = BoxActions(PAPER) if kind == "box" else GridActions(QUICK_GRID.action)
    check_env(make_env(codec), warn=True)


@pytest.mark.parametrize("kind", ["box", "grid"])
def test_torch_vec_env_matches_the_gymnasium_env(kind):
    _sb3()
    from ttdp.sim.rl_envs import make_env, make_vec_env

    codec = BoxActions(PAPER) if kind == "box" else GridActions(TINY_GRID.action)
    n = 4
    venv = make_vec_env(codec, n, PAPER, seed=3)
    obs = venv.reset()
    x0 = venv.states.clone()
    envs = [make_env(codec) for _ in range(n)]
    ref = np.stack([e.reset(options={"state": x0[i].numpy()})[0] for i, e in enumerate(envs)])
    np.testing.assert_allclose(obs, ref, rtol=0, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(30):
        if kind == "box":
            a = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        else:
            a = rng.integers(0, codec.n, n)
        obs, r, done, _ = venv.step(a)
        ref = [e.step(a[i]) for i, e in enumerate(envs)]
        np.testing.assert_allclose(obs, np.stack([q[0] for q in ref]), rtol=0, atol=1e-5)
        np.testing.assert_allclose(r, [q[1] for q in ref], rtol=1e-5, atol=1e-9)
        assert not done.any()


def test_torch_vec_env_resets_finished_episodes():
    _sb3()
    from ttdp.sim.rl_envs import make_vec_env

    venv = make_vec_env(BoxActions(PAPER), 3, PAPER, seconds=10 * PAPER.dt, seed=1)
    venv.reset()
    a = np.zeros((3, 3), dtype=np.float32)
    for t in range(10):
        obs, r, done, infos = venv.step(a)
        assert done.all() == (t == 9)
    for info in infos:
        assert info["TimeLimit.truncated"] and info["episode"]["l"] == 10
        assert info["terminal_observation"].shape == (OBS_DIM,)
    assert (venv.t == 0).all()
    np.testing.assert_allclose(obs, observe(venv.states).float().numpy(), atol=1e-7)
    # seeded: the same seed draws the same starts
    a1 = make_vec_env(BoxActions(PAPER), 3, PAPER, seed=7).reset()
    a2 = make_vec_env(BoxActions(PAPER), 3, PAPER, seed=7).reset()
    np.testing.assert_array_equal(a1, a2)


@pytest.mark.parametrize("algo", ["PPO", "SAC", "QRDQN"])
def test_smoke_train_and_evaluate_each_algorithm(algo):
    _sb3()
    from ttdp.sim.rl_envs import make_vec_env

    torch.manual_seed(0)
    if algo == "QRDQN":
        from sb3_contrib import QRDQN as cls  # noqa: N813

        codec, kw = GridActions(TINY_GRID.action), dict(learning_starts=50,
                                                      policy_kwargs=dict(n_quantiles=5))
    else:
        import stable_baselines3 as sb3

        cls, codec = getattr(sb3, algo), BoxActions(PAPER)
        kw = dict(n_steps=64, batch_size=64) if algo == "PPO" else dict(learning_starts=50)
    env = make_vec_env(codec, 4, PAPER, seed=0)
    model = cls("MlpPolicy", env, seed=0, device="cpu", **kw)
    model.learn(total_timesteps=300)
    assert model.num_timesteps >= 300
    x0 = initial_states("central", 8)
    res = rollout(sb3_policy(model, codec, PAPER), x0, PAPER, n_steps=40)
    u = res.actions.reshape(-1, 3)
    assert torch.isfinite(res.returns).all()
    assert (u[:, 0] >= 0).all() and (u[:, 0] <= PAPER.v_n_bounds[1] + 1e-12).all()
    assert set(u[:, 2].unique().tolist()) <= {0.0, 1.0, 2.0, 3.0}


def test_rl_module_imports_no_sb3():
    import subprocess
    import sys

    code = ("import sys, ttdp.sim.rl; "
            "assert 'stable_baselines3' not in sys.modules and 'sb3_contrib' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
