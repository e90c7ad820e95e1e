"""MuJoCo backend: the model, open-loop pushes against the quasi-static model's qualitative facts,
face switches, the disturbance and closed-loop rollouts through the common protocol."""

import math

import pytest
import torch

pytest.importorskip("mujoco")

from ttdp.sim import PAPER_DISTURBANCE, CentrePushBaseline, rollout  # noqa: E402
from ttdp.sim.mujoco import MujocoSimulator, open_loop, rollout_mujoco  # noqa: E402
from ttdp.sim.mujoco_model import MujocoConfig, build_mjcf, substeps, support_c  # noqa: E402
from ttdp.systems.pusher_slider import PAPER, step, uniform_c, with_load  # noqa: E402

F64 = torch.float64


def _x(*rows):
    return torch.tensor(rows, dtype=F64)


def _push(x0, u, steps, params=PAPER):
    return open_loop(x0, u.expand(steps, *u.shape), params)


def test_support_grid_c_tends_to_the_uniform_value():
    a = PAPER.half_side
    assert support_c(a, 5) == pytest.approx(0.04498, abs=1e-5)
    assert support_c(a, 7) == pytest.approx(0.04547, abs=1e-5)
    assert abs(support_c(a, 60) - uniform_c(a)) < 2e-5
    # the grid's c increases monotonically toward the uniform-pressure value
    assert support_c(a, 5) < support_c(a, 7) < support_c(a, 10) < uniform_c(a)


def test_model_has_whole_substeps_and_explicit_pairs():
    import mujoco

    k, h = substeps(PAPER, MujocoConfig())
    assert k * h == pytest.approx(PAPER.dt) and h <= 0.002
    m = mujoco.MjModel.from_xml_string(build_mjcf(PAPER, MujocoConfig(support_grid=3), 2))
    assert m.npair == 2 * (9 + 1) and m.nu == 2 * 4  # velocity and integral servo per axis
    with pytest.raises(ValueError, match="timeconst"):
        substeps(PAPER, MujocoConfig(timeconst=0.001))


def test_block_at_rest_stays_and_free_pusher_moves_by_command():
    x0 = _x([0.1, -0.2, 0.3, -0.09, 0.01, 2.0])
    xs = _push(x0, _x([-0.01, 0.02, 2.0]), 20)  # v_n < 0: moving away, free
    assert torch.allclose(xs[-1, 0, :3], x0[0, :3], atol=1e-6)
    # the pusher moved by (v_n, v_t) dt per step in the face frame (velocity actuator lag ~0)
    assert xs[-1, 0, 3] == pytest.approx(-0.09 - 0.01 * 20 * PAPER.dt, abs=2e-4)
    assert xs[-1, 0, 4] == pytest.approx(0.01 + 0.02 * 20 * PAPER.dt, abs=2e-4)


@pytest.mark.parametrize("face, direction", [(0, (1, 0)), (1, (0, 1)), (2, (-1, 0)), (3, (0, -1))])
def test_centre_push_translates_along_the_face_normal(face, direction):
    x0 = _x([0.0, 0.0, 0.0, PAPER.x_touch, 0.0, float(face)])
    xs = _push(x0, _x([0.05, 0.0, float(face)]), 20)
    d = xs[-1, 0, :2] - x0[0, :2]
    # the servo lags by F / kp behind its integrated command under the block's sliding
    # friction F = mu_g m g (its integral part leaves no speed error)
    cfg = MujocoConfig()
    travel = 0.05 * 20 * PAPER.dt - PAPER.mu_g * cfg.block_mass * 9.81 / cfg.pusher_kp
    assert float(d @ torch.tensor(direction, dtype=F64)) == pytest.approx(travel, abs=3e-4)
    assert abs(float(xs[-1, 0, 2])) < 2e-3  # no rotation
    assert abs(float(d[0] * direction[1] - d[1] * direction[0])) < 5e-4


@pytest.mark.parametrize("p_y", [0.0, 0.02])
def test_reversing_v_t_does_not_kick_the_block(p_y):
    # a steady push, then v_t reversed every step (the policy's bang-bang commands): the block
    # never moves much faster than the pusher (0.14 m/s at most); a stiff servo kicks it
    x0 = _x([0.0, 0.0, 0.0, PAPER.x_touch, p_y, 0.0])
    u = torch.zeros(24, 1, 3, dtype=F64)
    u[:, 0, 0] = 0.1
    u[12:, 0, 1] = torch.tensor([0.1, -0.1] * 6, dtype=F64)

    def top_speed(cfg):
        xs = open_loop(x0, u, PAPER, cfg)
        return float((xs[1:, 0, :2] - xs[:-1, 0, :2]).norm(dim=1).max()) / PAPER.dt

    assert top_speed(MujocoConfig()) < 0.25
    assert top_speed(MujocoConfig(pusher_kv=2000.0)) > 0.4


def test_off_centre_push_turns_like_the_model_and_mirrors():
    steps = 20
    x0 = _x([0.0, 0.0, 0.0, PAPER.x_touch, 0.02, 0.0], [0.0, 0.0, 0.0, PAPER.x_touch, -0.02, 0.0])
    u = _x([0.05, 0.0, 0.0], [0.05, 0.0, 0.0])
    xs = _push(x0, u, steps)
    xa = x0
    for _ in range(steps):
        xa = step(xa, u, PAPER)
    th_mj, th_model = xs[-1, :, 2], xa[:, 2]
    assert th_mj[0] < 0 < th_mj[1]  # clockwise for p_y > 0
    assert float(th_mj[0] + th_mj[1]) == pytest.approx(0.0, abs=1e-4)
    # same direction and size within a factor 2 (the engines differ in the limit surface)
    assert 0.5 < float(th_mj[0] / th_model[0]) < 2.0
    assert torch.allclose(xs[-1, :, :2], xa[:, :2], atol=5e-3)


def test_face_switch_teleports_with_the_face_coordinates():
    sim = MujocoSimulator(PAPER)
    x = sim.reset(_x([0.0, 0.0, 0.4, PAPER.x_touch, 0.015, 0.0]))
    nxt, mode = sim.step(torch.tensor([0]), x, _x([0.0, 0.0, 2.0]))
    assert int(nxt[0, 5]) == 2
    assert float(nxt[0, 4]) == pytest.approx(0.015, abs=1e-6)
    assert float(nxt[0, 3]) == PAPER.x_touch  # within the clearance: reads as touching
    assert torch.allclose(nxt[0, :3], x[0, :3], atol=1e-6)  # v_n = 0: the block stays
    # pushing on face 2 at theta = 0.4 moves the block along -x_B
    xs = [nxt]
    for _ in range(10):
        xs.append(sim.step(torch.tensor([0]), xs[-1], _x([0.05, 0.0, 2.0]))[0])
    d = xs[-1][0, :2] - x[0, :2]
    assert float(d @ torch.tensor([-math.cos(0.4), -math.sin(0.4)], dtype=F64)) > 0.008


def test_disturbance_moves_the_block_and_knocks_the_pusher_off():
    sim = MujocoSimulator(PAPER)
    x = sim.reset(_x([0.1, 0.0, 3.0, PAPER.x_touch, 0.01, 1.0], [0.0, 0.1, 0.0, -0.08, 0.0, 0.0]))
    out = sim.disturb(x, torch.tensor([True, False]), (0.1, 0.03, math.pi / 2))
    assert float(out[0, 0]) == pytest.approx(0.2, abs=1e-9)
    assert float(out[0, 1]) == pytest.approx(0.03, abs=1e-9)
    assert float(out[0, 2]) == pytest.approx(3.0 + math.pi / 2 - 2 * math.pi, abs=1e-6)
    assert float(out[0, 3]) == pytest.approx(PAPER.p_x_min, abs=1e-9)
    assert float(out[0, 4]) == pytest.approx(0.01, abs=1e-9) and int(out[0, 5]) == 1
    assert torch.allclose(out[1], x[1])


def test_weighted_block_turns_toward_the_heavy_side():
    # load 2 cm toward face 3 (+y_B); a centre push on face 0 then turns the block like the
    # weighted quasi-static model does (sign), while the centred load stays straight
    p = with_load(PAPER, offset=(0.0, 0.02))
    x0 = _x([0.0, 0.0, 0.0, PAPER.x_touch, 0.0, 0.0])
    u = _x([0.05, 0.0, 0.0])
    th = float(_push(x0, u, 20, p)[-1, 0, 2])
    xa = x0
    for _ in range(20):
        xa = step(xa, u, p)
    assert th * float(xa[0, 2]) > 0 and abs(th) > 5e-3


def test_closed_loop_rollout_uses_the_common_protocol():
    def policy(x):  # push face 0 straight at full speed, whatever the state
        return torch.tensor([0.1, 0.0, 0.0], dtype=x.dtype).expand(x.shape[0], 3)

    x0 = _x([-0.2, 0.02, 0.0, -0.08, 0.0, 0.0], [0.47, 0.0, 0.0, PAPER.x_touch, 0.0, 0.0])
    res_mj = rollout_mujoco(policy, x0, PAPER, n_steps=40)
    res = rollout(policy, x0, PAPER, n_steps=40)
    assert res_mj.states.shape == res.states.shape
    # the second episode is pushed across x = 0.5 and ends there, as in the model
    assert bool(res_mj.left_domain[1]) and bool(res.left_domain[1])
    assert abs(int(res_mj.exit_step[1]) - int(res.exit_step[1])) <= 2
    assert not bool(res_mj.left_domain[0])
    assert torch.allclose(res_mj.final_states[0, :3], res.final_states[0, :3], atol=3e-3)
    assert res_mj.metrics.n == 2 and res_mj.metrics.left_domain_rate == 0.5


def test_centre_push_baseline_reaches_the_goal_in_both():
    policy = CentrePushBaseline(PAPER)
    x0 = _x([0.1, 0.05, 0.0, -0.08, 0.0, 2.0])
    res_mj = rollout_mujoco(policy, x0, PAPER, n_steps=120)
    res = rollout(policy, x0, PAPER, n_steps=120)
    assert float(res.final_states[0, :2].norm()) < 0.02
    assert float(res_mj.final_states[0, :2].norm()) < 0.03


def test_disturbed_rollout_applies_the_push_once():
    policy = CentrePushBaseline(PAPER)
    x0 = _x([0.06, 0.0, 0.0, PAPER.x_touch, 0.0, 2.0])
    res = rollout_mujoco(policy, x0, PAPER, n_steps=100, disturbance=PAPER_DISTURBANCE)
    k = int(res.disturbed_step[0])
    assert k > 0
    jump = res.states[k, 0, :2] - res.states[k - 1, 0, :2]
    assert float(jump[0]) == pytest.approx(0.1, abs=5e-3)


def test_free_steps_without_physics_match_the_physics():
    import dataclasses

    x0 = _x([0.1, 0.0, 0.3, PAPER.x_touch, 0.02, 0.0])
    seq = [[0.05, 0.0, 0.0]] * 6 + [[-0.05, 0.02, 0.0]] * 3 + [[0.0, 0.01, 0.0]] * 4
    u = torch.tensor(seq, dtype=F64)[:, None]
    full = MujocoConfig(skip_free_steps=False)
    a, b = open_loop(x0, u, PAPER), open_loop(x0, u, PAPER, full)
    # the servo's lag (mass / kv, and the position lag F / kp it had while pushing, which a
    # free step drops) is all that differs: hundredths of a millimetre
    assert torch.allclose(a, b, atol=1e-4)
    sim = MujocoSimulator(PAPER)
    sim.reset(x0)
    for k in range(u.shape[0]):
        sim.step(torch.tensor([0]), x0, u[k])
    assert sim.steps_skipped >= 4 and sim.steps_simulated >= 6
    assert dataclasses.replace(full, skip_free_steps=True) == MujocoConfig()


def test_mujoco_step_is_a_picklable_transition_and_builds_a_problem():
    import pickle

    from ttdp.dp.executors import DistributedStep
    from ttdp.sim.mujoco_step import MujocoStep, make_mujoco_problem
    from ttdp.systems.pusher_slider.presets import get_train_preset

    x = _x([0.0, 0.0, 0.0, PAPER.x_touch, 0.0, 0.0], [0.1, 0.1, 1.0, -0.08, 0.01, 3.0])
    u = _x([0.05, 0.0, 0.0], [0.02, 0.0, 3.0])
    f = pickle.loads(pickle.dumps(MujocoStep(PAPER)))
    nxt = f(x, u)
    assert torch.equal(nxt, open_loop(x, u[None], PAPER)[1])
    # from rest the block follows the pusher without a launch: v dt less the servo's position
    # lag F / kp under the sliding friction F = mu_g m g (see docs/mujoco.md)
    cfg = MujocoConfig()
    lag = PAPER.mu_g * cfg.block_mass * 9.81 / cfg.pusher_kp
    assert float(nxt[0, 0]) == pytest.approx(0.05 * PAPER.dt - lag, abs=5e-5)
    assert torch.equal(DistributedStep(f, chunk_size=1)(x, u), nxt)
    preset = get_train_preset("tiny")
    problem, step = make_mujoco_problem(preset.grids, preset.params)
    assert problem.name == "pusher_slider_mujoco" and step.stats.points > 0  # the probe ran
