"""Pusher-slider: weighted block (25), disturbance (26), rewards (27, 28), projection (30),
compat preset against the authors' code (31), grids, batches, dtypes, symmetries, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from pusher_ref import authors_cost, authors_step, ref_step, rot

from ttdp.systems.pusher_slider import (
    AUTHORS_CODE,
    PAPER,
    PAPER_GRID,
    QUICK_GRID,
    TINY_GRID,
    WEIGHTED,
    Mode,
    RewardConfig,
    centre_of_pressure,
    derivatives,
    disturb,
    get_params,
    limit_surface_c,
    mode,
    pressure,
    project,
    reward,
    step,
    step_with_mode,
    with_load,
    wrap_angle,
)

XT = -0.065
F64 = torch.float64


def T(rows, dtype=F64):
    return torch.tensor(rows, dtype=dtype)


def random_batch(n, seed, *, touching_fraction=0.7, dtype=F64):
    g = torch.Generator().manual_seed(seed)
    r = lambda: torch.rand(n, generator=g, dtype=F64)  # noqa: E731
    px = torch.where(r() < touching_fraction, torch.full((n,), XT, dtype=F64), -0.1 + 0.035 * r())
    states = torch.stack(
        [
            r() - 0.5,
            r() - 0.5,
            (r() - 0.5) * 2 * math.pi,
            px,
            (r() - 0.5) * 0.12,
            torch.randint(0, 4, (n,), generator=g).to(F64),
        ],
        1,
    )
    actions = torch.stack(
        [r() * 0.1, (r() - 0.5) * 0.2, torch.randint(0, 4, (n,), generator=g).to(F64)], 1
    )
    return states.to(dtype), actions.to(dtype)


# 25: weighted block -------------------------------------------------------------------------
def _midpoint(n=1200, a=0.06):
    g = (torch.arange(n, dtype=F64) + 0.5) * (2 * a / n) - a
    gx, gy = torch.meshgrid(g, g, indexing="ij")
    return torch.stack([gx, gy], -1)


def test_weighted_centre_of_pressure_and_c():
    rho = centre_of_pressure((0.02, 0.0), 3.0)
    assert rho == pytest.approx((0.015, 0.0))  # (3/4) d
    assert WEIGHTED.rho == pytest.approx((0.015, 0.0))
    pts = _midpoint()
    p = pressure(pts, 0.06, rho)
    assert float(p.min()) >= 0
    assert float(p.mean()) == pytest.approx(1.0, rel=1e-12)
    # first moment of the pressure sits at rho
    assert float((p * pts[..., 0]).mean()) == pytest.approx(0.015, rel=1e-5)
    assert abs(float((p * pts[..., 1]).mean())) < 1e-12
    # c_w by an independent midpoint rule
    dist = (pts - torch.tensor(rho, dtype=F64)).norm(dim=-1)
    c_mid = float((p * dist).mean())
    assert WEIGHTED.c == pytest.approx(c_mid, rel=2e-6)
    assert WEIGHTED.c == pytest.approx(0.0433390, abs=1e-7)
    rho2 = centre_of_pressure((0.01, -0.012), 3.0)
    p2 = pressure(pts, 0.06, rho2)
    c2_mid = float((p2 * (pts - torch.tensor(rho2, dtype=F64)).norm(dim=-1)).mean())
    assert limit_surface_c(0.06, rho2) == pytest.approx(c2_mid, rel=2e-6)


def test_centred_weight_equals_nominal():
    centred = with_load(PAPER, offset=(0.0, 0.0), mass_ratio=3.0)
    s, u = random_batch(300, 3)
    torch.testing.assert_close(step(s, u, centred), step(s, u, PAPER), rtol=0, atol=0)


def test_weighted_push_directions_match_direct_solve():
    c_w, rho = WEIGHTED.c, np.array(WEIGHTED.rho)
    # face 0 centre push: the push line passes through rho -> straight, no rotation
    x, m = step_with_mode(T([[0, 0, 0, XT, 0.0, 0]]), T([[0.1, 0.0, 0]]), WEIGHTED)
    assert int(m[0]) == Mode.STICK
    np.testing.assert_allclose(x[0, :3].numpy(), [0.0025, 0, 0], atol=1e-16)
    # face 1 centre push: rho lies right of the push line -> clockwise turn
    for k, y, v_t in [(1, 0.0, 0.0), (2, 0.01, 0.02), (3, -0.03, 0.0), (0, 0.04, -0.05)]:
        x, m = step_with_mode(T([[0.1, 0.1, 0.3, XT, y, k]]), T([[0.08, v_t, k]]), WEIGHTED)
        ref, name = ref_step([0.1, 0.1, 0.3, XT, y, k], [0.08, v_t, k], c=c_w, rho=tuple(rho))
        names = {"stick": Mode.STICK, "up": Mode.SLIDE_UP, "down": Mode.SLIDE_DOWN}
        assert int(m[0]) == names[name]
        np.testing.assert_allclose(x[0].numpy(), ref, rtol=1e-11, atol=1e-16)
        if k == 1:
            assert float(x[0, 2]) < 0.3
    # kinematics: the contact point still moves with the pusher when sticking (face 1)
    rates, m = derivatives(T([[0, 0, 0, XT, 0.0, 1]]), T([[0.1, 0.0, 1]]), WEIGHTED)
    assert int(m[0]) == Mode.STICK and float(rates[0, 2]) < 0
    v, om = rates[0, :2].numpy(), float(rates[0, 2])
    contact = np.array([0.0, -0.06])  # face 1 contact point in the body frame
    assert np.allclose(v + om * np.array([-contact[1], contact[0]]), [0.0, 0.1], atol=1e-14)


def test_weight_outside_kern_rejected():
    assert 4 * 0.06 / 9 == pytest.approx(0.026667, abs=1e-6)
    with_load(PAPER, offset=(0.0266, 0.0))
    with_load(PAPER, offset=(0.013, -0.013))
    with pytest.raises(ValueError, match="kern"):
        with_load(PAPER, offset=(0.027, 0.0))
    with pytest.raises(ValueError, match="kern"):
        with_load(PAPER, offset=(0.02, 0.01))
    with pytest.raises(ValueError, match="kern"):
        limit_surface_c(0.06, (0.03, 0.0))


# 26: disturbance ----------------------------------------------------------------------------
def test_disturbance_additive_and_absolute():
    s = T([[0.1, -0.05, 2.0, XT, 0.01, 3], [0.0, 0.0, 0.0, XT, 0.0, 1]])
    d = disturb(s, PAPER)
    np.testing.assert_allclose(
        d[0].numpy(), [0.2, -0.02, 2.0 + math.pi / 2 - 2 * math.pi, -0.1, 0.01, 3], atol=1e-15
    )
    assert -math.pi <= float(d[0, 2]) < math.pi
    d2 = disturb(s, PAPER, absolute=True)
    np.testing.assert_allclose(d2[:, :4].numpy(), [[0.1, 0.03, math.pi / 2, -0.1]] * 2, atol=1e-15)
    masked = disturb(s, PAPER, mask=torch.tensor([False, True]))
    torch.testing.assert_close(masked[0], s[0])
    np.testing.assert_allclose(masked[1].numpy(), [0.1, 0.03, math.pi / 2, -0.1, 0, 1], atol=1e-15)
    # after the knock-off the pusher is separated: the next push is a free move
    assert int(mode(d, T([[0.1, 0.0, 3], [0.1, 0.0, 1]]), PAPER)[0]) == Mode.FREE


# 27, 28: rewards ----------------------------------------------------------------------------
def test_paper_reward_values():
    s = T([[0.03, -0.04, 0.5, -0.08, 0.0, 0]] * 4)
    s[3, 2] = 2 * math.pi - 0.5  # unwrapped input: same as -0.5
    u = T([[0.06, 0.08, 0], [0.06, 0.08, 1], [0.0, 0.0, 0], [0.06, 0.08, 0]])
    r = reward(s, u, PAPER).numpy()
    q = math.sqrt(0.03**2 + 0.04**2 + 0.25)  # 0.5024938
    assert q == pytest.approx(0.5024938, abs=1e-7)
    np.testing.assert_allclose(r, [-q * 1.0001, -q * 1.1001, -q, -q * 1.0001], rtol=1e-12)
    w = RewardConfig(weights=(1.0, 1.0, 0.0))
    assert float(reward(s[:1], u[:1], PAPER, w)) == pytest.approx(-0.05 * 1.0001, rel=1e-12)
    assert float(reward(T([[0, 0, 0, XT, 0, 0]]), T([[0.1, 0, 2]]), PAPER)) == 0.0  # free at goal


def test_authors_reward_values():
    cfg = RewardConfig(mode="authors")
    # pusher separated: the block stays, so both states share the pose; a switch adds 1
    s = T([[0.03, -0.04, 0.5, -0.08, 0.0, 0]])
    r = float(reward(s, T([[0.1, 0.0, 1]]), PAPER, cfg))
    assert r == pytest.approx(-(0.5 * 0.05 / 0.005 + 0.5 * 0.5 / (0.01 * math.pi) + 1), rel=1e-12)
    assert r == pytest.approx(-13.957747, abs=1e-6)
    # centre push from (0.1, 0, 0): next s_x = 0.1025, e_p = 0.10125 -> cost 10.125
    r2 = float(reward(T([[0.1, 0, 0, XT, 0, 0]]), T([[0.1, 0, 0]]), PAPER, cfg))
    assert r2 == pytest.approx(-10.125, rel=1e-12)
    # against the transcription of the authors' cost on random samples (compat dynamics)
    s, u = random_batch(50, 7)
    got = reward(s, u, AUTHORS_CODE).numpy()
    nxt = step(s, u, AUTHORS_CODE).numpy()
    want = [-authors_cost(s[i].numpy(), u[i].numpy(), nxt[i]) for i in range(50)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


# 30: projection -----------------------------------------------------------------------------
def test_project_clamps_to_domain():
    s = T([[0.7, -0.6, 3.5, -0.2, 0.09, 2], [0.1, 0.2, -0.3, -0.07, 0.01, 1]])
    p = project(s, PAPER)
    np.testing.assert_allclose(
        p[0].numpy(), [0.5, -0.5, 3.5 - 2 * math.pi, -0.1, 0.06, 2], atol=1e-15
    )
    torch.testing.assert_close(p[1], s[1])
    # dynamics leave the block position alone
    x = step(T([[0.499, 0, 0, XT, 0, 0]]), T([[0.1, 0, 0]]), PAPER)
    assert float(x[0, 0]) == pytest.approx(0.5015)
    pa = project(s, AUTHORS_CODE)  # no wrap: the angle is clamped like the authors' lookups
    assert float(pa[0, 2]) == pytest.approx(math.pi)


# 31: compat preset against the authors' code ------------------------------------------------
def test_authors_code_preset_matches_transcription():
    p = AUTHORS_CODE
    assert p.x_c == XT and p.contact_tol == 5e-3 and not p.snap and not p.clip_py
    assert not p.wrap_angle and p.reward.mode == "authors"
    s, u = random_batch(400, 11)
    # pushers inside the 5 mm band (not on the face) also push in their code
    band = torch.rand(400, generator=torch.Generator().manual_seed(5), dtype=F64) < 0.3
    s[:, 3] = torch.where(band, XT - 0.004 * torch.rand(400, dtype=F64), s[:, 3])
    s[:, 2] *= 1.5  # unwrapped angles stay unwrapped
    s[:, 4] *= 1.3  # p_y past the face edge is not clipped
    got = step(s, u, p).numpy()
    want = np.array(
        [authors_step(s[i].numpy(), u[i].numpy(), q_uses_state_px=False) for i in range(400)]
    )
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-16)
    # with their Q (state p_x inside Q) the two agree wherever the pusher sits on the face
    on_face = (s[:, 3] == XT).numpy() | (s[:, 3] < XT - 5e-3).numpy()
    theirs = np.array([authors_step(s[i].numpy(), u[i].numpy()) for i in range(400)])
    np.testing.assert_allclose(got[on_face], theirs[on_face], rtol=1e-12, atol=1e-16)
    assert np.abs(got[~on_face] - theirs[~on_face]).max() > 0
    # the 5 mm band: a pusher 4 mm short pushes; 6 mm short moves freely, without snapping
    x, m = step_with_mode(
        T([[0, 0, 0, XT - 0.004, 0, 0], [0, 0, 0, XT - 0.006, 0, 0]]),
        T([[0.1, 0, 0], [0.1, 0, 0]]),
        p,
    )
    assert m.tolist() == [Mode.STICK, Mode.FREE]
    assert float(x[1, 3]) == pytest.approx(XT - 0.006 + 0.0025)


# grids --------------------------------------------------------------------------------------
def test_grids():
    g = PAPER_GRID
    assert g.state.shape == (201, 201, 200, 8, 200, 4)
    assert g.action.shape == (50, 50, 4)
    assert g.state.names == ("s_x", "s_y", "s_theta", "p_x", "p_y", "face")
    assert g.action.names == ("v_n", "v_t", "c_n")
    assert g.state.discrete_mask == (False,) * 5 + (True,)
    th = g.state[2]
    assert (
        th.periodic and th.period == pytest.approx(2 * math.pi) and th.lo == pytest.approx(-math.pi)
    )
    assert g.state[3].lo == -0.1 and g.state[3].hi == XT
    assert g.state[4].lo == -0.06 and g.state[4].hi == 0.06
    assert g.action[0].lo == 0.0 and g.action[0].hi == 0.1 and g.action[1].lo == -0.1
    assert g.joint.d == 9
    assert g.state[3].nodes[-1] == XT and min(abs(v) for v in g.state[0].nodes) < 1e-12
    for q in (QUICK_GRID, TINY_GRID):
        for k in (0, 1, 2, 4):  # a node at the goal and at the face centre
            assert min(abs(v) for v in q.state[k].nodes) < 1e-12
        assert min(abs(v) for v in q.action[1].nodes) < 1e-12
        assert q.state[3].nodes[-1] == XT
    assert QUICK_GRID.state.shape == (63, 63, 48, 8, 17, 4)
    assert QUICK_GRID.action.shape == (11, 11, 4)
    # margin past the domain, graded nodes: finest at the target, none within a step of the edge
    for q in (QUICK_GRID, PAPER_GRID):
        x = torch.tensor(q.state[0].nodes, dtype=torch.float64)
        assert float(x[0]) == pytest.approx(-0.62) and float(x[-1]) == pytest.approx(0.62)
        assert bool((x[1:] > x[:-1]).all())
    xq = torch.tensor(QUICK_GRID.state[0].nodes, dtype=torch.float64)
    h = xq[1:] - xq[:-1]
    assert float(h.min()) == pytest.approx(float(h[31])) and float(h.max()) > 8 * float(h.min())
    assert float((xq.abs() - 0.5).abs().min()) > 0.0036
    assert get_params("authors_code") is AUTHORS_CODE


# batches, dtypes, symmetry, errors ----------------------------------------------------------
def test_batch_of_mixed_modes_equals_per_sample():
    s, u = random_batch(256, 21)
    s[:16, 4] = 0.0
    u[:16, 1] = torch.linspace(-0.1, 0.1, 16, dtype=F64)  # all four modes present
    nxt, m = step_with_mode(s, u, PAPER)
    assert set(m.tolist()) == {0, 1, 2, 3}
    for i in range(256):
        xi, mi = step_with_mode(s[i : i + 1], u[i : i + 1], PAPER)
        assert torch.equal(xi[0], nxt[i]) and int(mi[0]) == int(m[i])
        ref, name = ref_step(s[i].numpy(), u[i].numpy())
        assert {"stick": 0, "up": 1, "down": 2, "free": 3}[name] == int(m[i])
        np.testing.assert_allclose(nxt[i].numpy(), ref, rtol=1e-10, atol=1e-15)


def test_float32_close_to_float64():
    s, u = random_batch(500, 4)
    # keep samples away from the cone edges, where the mode may flip within float32 round-off
    m64 = mode(s, u, PAPER)
    x64 = step(s, u, PAPER)
    x32 = step(s.float(), u.float(), PAPER)
    assert x32.dtype == torch.float32
    same = mode(s.float(), u.float(), PAPER) == m64
    assert float(same.double().mean()) > 0.99
    torch.testing.assert_close(x32[same].double(), x64[same], rtol=1e-5, atol=2e-6)
    r32 = reward(s.float(), u.float(), PAPER)
    torch.testing.assert_close(r32.double(), reward(s, u, PAPER), rtol=1e-5, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    theta=st.floats(-3.0, 3.0),
    y=st.floats(-0.06, 0.06),
    v_n=st.floats(0.0, 0.1),
    v_t=st.floats(-0.1, 0.1),
    k=st.integers(0, 3),
    phi=st.floats(-3.0, 3.0),
)
def test_rotation_and_face_symmetry(theta, y, v_n, v_t, k, phi):
    s0 = T([[0.0, 0.0, theta, XT, y, k]])
    u = T([[v_n, v_t, k]])
    base, m0 = step_with_mode(s0, u, PAPER.replace(wrap_angle=False))
    s1 = s0.clone()
    s1[0, 2] = theta + phi
    rotd, m1 = step_with_mode(s1, u, PAPER.replace(wrap_angle=False))
    assert int(m0[0]) == int(m1[0])
    np.testing.assert_allclose(rotd[0, :2].numpy(), rot(phi) @ base[0, :2].numpy(), atol=1e-15)
    assert float(rotd[0, 2] - s1[0, 2]) == pytest.approx(float(base[0, 2] - s0[0, 2]), abs=1e-14)
    # the same local push on face 0 at angle theta + k pi/2 is the same world motion
    s2 = T([[0.0, 0.0, theta + k * math.pi / 2, XT, y, 0]])
    face0 = step(s2, T([[v_n, v_t, 0]]), PAPER.replace(wrap_angle=False))
    np.testing.assert_allclose(face0[0, :2].numpy(), base[0, :2].numpy(), atol=1e-15)


def test_bad_inputs_raise_named_errors():
    s, u = random_batch(4, 0)
    with pytest.raises(ValueError, match="'states'.*shape"):
        step(s[:, :5], u, PAPER)
    with pytest.raises(ValueError, match="'actions'.*shape"):
        step(s, u[:3], PAPER)
    with pytest.raises(TypeError, match="'states'"):
        step(s.long(), u, PAPER)
    with pytest.raises(TypeError, match="'actions'"):
        step(s, [[0.1, 0.0, 0]] * 4, PAPER)
    bad = u.clone()
    bad[2, 2] = 4.0
    with pytest.raises(ValueError, match="'actions'.*face index.*row 2"):
        step(s, bad, PAPER)
    bad[2, 2] = 1.5
    with pytest.raises(ValueError, match="face index"):
        mode(s, bad, PAPER)
    bs = s.clone()
    bs[1, 5] = -1.0
    with pytest.raises(ValueError, match="'states'.*face index"):
        step(bs, u, PAPER)
    bs = s.clone()
    bs[0, 2] = float("nan")
    with pytest.raises(ValueError, match="'states'.*non-finite"):
        step(bs, u, PAPER)
    bu = u.clone()
    bu[3, 0] = float("inf")
    with pytest.raises(ValueError, match="'actions'.*non-finite"):
        reward(s, bu, PAPER)
    with pytest.raises(ValueError, match="mu_p"):
        PAPER.replace(mu_p=2.0)
    with pytest.raises(ValueError, match="dt"):
        PAPER.replace(dt=0.0)
    with pytest.raises(ValueError, match="mode"):
        RewardConfig(mode="other")


def test_switch_costs_step_variant():
    p = PAPER.replace(switch_costs_step=True)
    s = T([[0.1, 0.0, 0.0, XT, 0.01, 0], [0.1, 0.0, 0.0, XT, 0.01, 2]])
    u = T([[0.1, 0.05, 2], [0.1, 0.0, 2]])
    x, m = step_with_mode(s, u, p)
    assert m.tolist() == [Mode.RELOCATE, Mode.STICK]
    np.testing.assert_array_equal(x[0].numpy(), [0.1, 0.0, 0.0, XT, 0.01, 2])
    torch.testing.assert_close(x[1], step(s[1:], u[1:], PAPER)[0])


def test_wrap_angle():
    th = T([math.pi, -math.pi, 3 * math.pi, -1e-300, 0.3, 7.0, -7.0])
    w = wrap_angle(th)
    assert bool(((w >= -math.pi) & (w < math.pi)).all())
    np.testing.assert_allclose(
        w.numpy(),
        [-math.pi, -math.pi, -math.pi, -1e-300, 0.3, 7.0 - 2 * math.pi, -7.0 + 2 * math.pi],
        atol=1e-15,
    )
    assert float(w[4]) == 0.3


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu():
    s, u = random_batch(512, 9)
    for dtype in (torch.float64, torch.float32):
        sc, uc = s.to("cuda", dtype), u.to("cuda", dtype)
        x, m = step_with_mode(sc, uc, WEIGHTED)
        assert x.device.type == "cuda" and x.dtype == dtype
        xr, mr = step_with_mode(s.to(dtype), u.to(dtype), WEIGHTED)
        same = m.cpu() == mr
        assert float(same.double().mean()) > 0.99
        tol = 1e-12 if dtype == torch.float64 else 2e-6
        torch.testing.assert_close(x.cpu()[same], xr[same], rtol=tol, atol=tol)
        r = reward(sc, uc, AUTHORS_CODE)
        assert r.device.type == "cuda"
