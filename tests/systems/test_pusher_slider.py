"""Sanity cases 1-24 and 32 of the pusher-slider spec (section 9).

Expected numbers come from closed forms derived from the spec's equations (written out below)
or from ``pusher_ref``, which solves the limit-surface relation directly, per sample.
Defaults: a = 0.06, r_p = 0.005, mu_p = 0.3, x_c = -a, x_touch = -0.065, dt = 0.025.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
import torch
from pusher_ref import edge_slope, ref_local, ref_step, rot

from ttdp.systems.pusher_slider import (
    PAPER,
    Mode,
    cone_slopes,
    derivatives,
    limit_surface_c,
    mode,
    pusher_world_position,
    step,
    step_with_mode,
    stick_threshold,
    uniform_c,
)

A = 0.06
XT = -0.065
XC = -0.06
MU = 0.3
DT = 0.025
C = 0.12 * (math.sqrt(2) + math.log(1 + math.sqrt(2))) / 6  # 0.045911743 m
C2 = C * C
F64 = torch.float64


def T(rows):
    return torch.tensor(rows, dtype=F64)


def one(state, action, params=PAPER):
    nxt, m = step_with_mode(T([state]), T([action]), params)
    return nxt[0].numpy(), Mode(int(m[0]))


# 1 ------------------------------------------------------------------------------------------
def test_c_closed_form_and_quadrature():
    assert C == pytest.approx(0.045911743, abs=1e-9)
    assert uniform_c(A) == pytest.approx(C, rel=1e-14)
    assert limit_surface_c(A, (0.0, 0.0)) == pytest.approx(C, rel=1e-12)
    # independent midpoint rule on the square (error ~ h^2)
    n = 1500
    g = (torch.arange(n, dtype=F64) + 0.5) * (2 * A / n) - A
    gx, gy = torch.meshgrid(g, g, indexing="ij")
    assert float(torch.sqrt(gx**2 + gy**2).mean()) == pytest.approx(C, rel=1e-6)
    assert PAPER.c == pytest.approx(C, rel=1e-14)


# 2 ------------------------------------------------------------------------------------------
def test_cone_slopes_values_and_symmetry():
    ys = [0.0, 0.01, 0.02, -0.02, 0.03, 0.06, -0.06]
    gt, gb = cone_slopes(T(ys), PAPER)
    for i, y in enumerate(ys):
        # edges of the friction cone pushed through the limit surface, solved directly
        assert float(gt[i]) == pytest.approx(edge_slope(XC, y, C, MU, +1), rel=1e-12)
        assert float(gb[i]) == pytest.approx(edge_slope(XC, y, C, MU, -1), rel=1e-12, abs=1e-15)
        assert float(gb[i]) < float(gt[i])
    # closed forms at y = 0: gamma_t = mu (c^2 + x_c^2) / c^2 = 0.812360 = -gamma_b
    g0 = MU * (C2 + XC**2) / C2
    assert g0 == pytest.approx(0.81236, abs=1e-5)
    assert float(gt[0]) == pytest.approx(g0, rel=1e-14)
    assert float(gb[0]) == pytest.approx(-g0, rel=1e-14)
    # y = 0.02 by hand: (mu c^2 + 0.0012 + mu 0.0036) / (c^2 + 0.0004 + 0.00036)
    assert float(gt[2]) == pytest.approx((MU * C2 + 0.0012 + MU * 0.0036) / (C2 + 0.00076))
    assert float(gt[2]) == pytest.approx(1.015509, abs=1e-6)
    assert float(gb[2]) == pytest.approx(-0.238544, abs=1e-6)
    # gamma_t(-y) = -gamma_b(y)
    y = T([0.0, 0.005, 0.013, 0.02, 0.03, 0.045, 0.06])
    gt_p, gb_p = cone_slopes(y, PAPER)
    gt_m, gb_m = cone_slopes(-y, PAPER)
    torch.testing.assert_close(gt_m, -gb_p, rtol=1e-13, atol=1e-15)
    torch.testing.assert_close(gb_m, -gt_p, rtol=1e-13, atol=1e-15)
    # for |y| large enough both slopes share a sign (y = 0.06: both positive)
    assert float(gb[5]) > 0 and float(gt[5]) > 0
    assert float(gt[6]) < 0 and float(gb[6]) < 0


# 3 ------------------------------------------------------------------------------------------
def test_stick_threshold():
    y_star = MU * (C2 + XC**2) / (-XC)  # gamma_b(y*) = 0
    assert y_star == pytest.approx(0.0285394, abs=1e-7)
    assert stick_threshold(PAPER) == pytest.approx(y_star, rel=1e-14)
    _, gb = cone_slopes(T([y_star, -y_star]), PAPER)
    assert abs(float(gb[0])) < 1e-14
    gt, _ = cone_slopes(T([-y_star]), PAPER)
    assert abs(float(gt[0])) < 1e-14
    for y, expect in [
        (y_star - 1e-4, Mode.STICK),
        (y_star + 1e-4, Mode.SLIDE_DOWN),
        (-(y_star - 1e-4), Mode.STICK),
        (-(y_star + 1e-4), Mode.SLIDE_UP),
    ]:
        assert one([0, 0, 0, XT, y, 0], [0.1, 0.0, 0])[1] == expect


# 4, 5 ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("face, direction", [(0, (1, 0)), (1, (0, 1)), (2, (-1, 0)), (3, (0, -1))])
def test_centre_push_each_face(face, direction):
    x, m = one([0.1, -0.2, 0.0, XT, 0.0, face], [0.1, 0.0, face])
    assert m == Mode.STICK
    # at y = 0, Q = diag(1, c^2/(c^2 + x_c^2)): the block moves at exactly v_n along +x_F
    np.testing.assert_allclose(
        x[:2], [0.1 + 0.0025 * direction[0], -0.2 + 0.0025 * direction[1]], atol=1e-15
    )
    assert x[2] == 0.0 and x[3] == XT and x[4] == 0.0 and x[5] == face


# 6 ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("theta, face", [(math.pi / 2, 0), (math.pi / 6, 1)])
def test_rotated_block(theta, face):
    x, _ = one([0.0, 0.0, theta, XT, 0.0, face], [0.1, 0.0, face])
    d = 0.0025 * np.array(
        [math.cos(theta + face * math.pi / 2), math.sin(theta + face * math.pi / 2)]
    )
    np.testing.assert_allclose(x[:2], d, atol=1e-15)
    assert x[2] == pytest.approx(theta, abs=1e-15)
    if face == 1:  # theta = pi/6 on face 1 pushes along 120 degrees
        np.testing.assert_allclose(x[:2], 0.0025 * np.array([-0.5, math.sqrt(3) / 2]), atol=1e-15)


# 7 ------------------------------------------------------------------------------------------
def test_off_centre_sticking_push_rotation_and_mirror():
    d = C2 + XC**2 + 0.02**2
    omega = -0.02 * 0.1 / d  # = -0.327445 rad/s, clockwise for y > 0
    assert omega == pytest.approx(-0.327445, abs=1e-6)
    v_f = np.array([(C2 + XC**2) / d * 0.1, XC * 0.02 / d * 0.1])
    for y, sgn in [(0.02, 1), (-0.02, -1)]:
        x, m = one([0, 0, 0, XT, y, 0], [0.1, 0.0, 0])
        assert m == Mode.STICK
        name, v_ref, om_ref, _ = ref_local(0.1, 0.0, y, x_c=XC, c=C, mu=MU)
        assert name == "stick"
        np.testing.assert_allclose(x[:2], DT * v_ref, rtol=1e-12)
        assert x[2] == pytest.approx(DT * om_ref, rel=1e-12)
        assert x[2] == pytest.approx(sgn * DT * omega, rel=1e-12)
        np.testing.assert_allclose(x[:2], DT * v_f * np.array([1, sgn]), rtol=1e-12)
        assert x[4] == y


# 8 ------------------------------------------------------------------------------------------
def test_beyond_threshold_slides_toward_centre():
    for y in (0.03, -0.03):
        x, m = one([0, 0, 0, XT, y, 0], [0.1, 0.0, 0])
        assert m == (Mode.SLIDE_DOWN if y > 0 else Mode.SLIDE_UP)
        g_b = (-MU * C2 - XC * 0.03 - MU * XC**2) / (C2 + 0.0009 + MU * XC * 0.03)
        assert g_b == pytest.approx(0.035510, abs=1e-6)
        # p_y rate = v_t - gamma v_n = -+ gamma_b v_n: toward the centre
        assert x[4] == pytest.approx(y - math.copysign(DT * g_b * 0.1, y), rel=1e-12)
        ref, name = ref_step([0, 0, 0, XT, y, 0], [0.1, 0.0, 0])
        assert name == ("down" if y > 0 else "up")
        np.testing.assert_allclose(x, ref, rtol=1e-11, atol=1e-16)


# 9 ------------------------------------------------------------------------------------------
def test_sticking_push_with_tangential_component():
    x, m = one([0, 0, 0, XT, 0.0, 0], [0.1, 0.05, 0])  # 0.05 < gamma_t(0) 0.1 = 0.0812
    assert m == Mode.STICK
    ref, name = ref_step([0, 0, 0, XT, 0.0, 0], [0.1, 0.05, 0])
    assert name == "stick"
    np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-17)
    # closed form at y = 0: v_F = (v_n, v_t c^2/(c^2+x_c^2)), omega = x_c v_t / (c^2+x_c^2)
    np.testing.assert_allclose(
        x[:3], DT * np.array([0.1, 0.05 * C2 / (C2 + XC**2), XC * 0.05 / (C2 + XC**2)]), rtol=1e-13
    )
    assert x[4] == 0.0


# 10 -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("v_t, expect", [(0.1, Mode.SLIDE_UP), (-0.1, Mode.SLIDE_DOWN)])
def test_sliding_at_centre_ratio_is_mu(v_t, expect):
    rates, m = derivatives(T([[0, 0, 0, XT, 0.0, 0]]), T([[0.05, v_t, 0]]), PAPER)
    assert Mode(int(m[0])) == expect
    r = rates[0].numpy()
    assert r[1] / r[0] == pytest.approx(math.copysign(MU, v_t), rel=1e-13)  # exactly mu
    g0 = MU * (C2 + XC**2) / C2
    assert r[4] == pytest.approx(v_t - math.copysign(g0, v_t) * 0.05, rel=1e-13)
    assert r[0] == pytest.approx(0.05, rel=1e-14)


# 11 -----------------------------------------------------------------------------------------
def test_continuity_at_cone_boundary():
    y = 0.01
    gt, gb = cone_slopes(T([y]), PAPER)
    for g, sign, outside in [(float(gt[0]), 1, Mode.SLIDE_UP), (float(gb[0]), -1, Mode.SLIDE_DOWN)]:
        v_n, eps = 0.08, 1e-9
        on, m_on = one([0, 0, 0.3, XT, y, 0], [v_n, g * v_n, 0])
        assert m_on == Mode.STICK  # a tie counts as sticking
        past, m_past = one([0, 0, 0.3, XT, y, 0], [v_n, g * v_n + sign * eps, 0])
        assert m_past == outside
        assert np.abs(past - on).max() < 2 * eps * DT  # continuous in v_t


# 12 -----------------------------------------------------------------------------------------
def test_free_mode():
    x, m = one([0.1, 0.2, 0.3, -0.08, 0.01, 1], [0.05, 0.02, 1])
    assert m == Mode.FREE
    np.testing.assert_array_equal(x[:3], [0.1, 0.2, 0.3])
    assert x[3] == pytest.approx(-0.08 + 0.05 * DT, abs=1e-16)
    assert x[4] == pytest.approx(0.01 + 0.02 * DT, abs=1e-16)


# 13 -----------------------------------------------------------------------------------------
def test_approach_snapping():
    x, m = one([0, 0, 0, -0.066, 0.0, 0], [0.1, 0.0, 0])
    assert m == Mode.FREE
    assert x[3] == XT  # -0.066 + 0.0025 = -0.0635 snapped to the face
    np.testing.assert_array_equal(x[:3], [0, 0, 0])  # block still in the arrival step
    x2, m2 = one(list(x), [0.1, 0.0, 0])
    assert m2 == Mode.STICK
    assert x2[0] == pytest.approx(0.0025, abs=1e-16)


# 14 -----------------------------------------------------------------------------------------
def test_zero_normal_speed_while_touching():
    x, m = one([0.1, 0.1, 0.2, XT, 0.0, 2], [0.0, 0.04, 2])
    assert m == Mode.FREE
    np.testing.assert_array_equal(x[:3], [0.1, 0.1, 0.2])
    assert x[3] == XT
    assert x[4] == pytest.approx(0.04 * DT, abs=1e-16)


# 15 -----------------------------------------------------------------------------------------
def test_face_switch_while_touching():
    x, m = one([0, 0, 0, XT, 0.01, 0], [0.1, 0.0, 2])
    assert m == Mode.STICK and x[5] == 2 and x[4] == 0.01
    _, v_ref, om_ref, _ = ref_local(0.1, 0.0, 0.01, x_c=XC, c=C, mu=MU)
    np.testing.assert_allclose(x[:2], DT * (rot(math.pi) @ v_ref), rtol=1e-12, atol=1e-18)
    assert x[0] < 0  # pushed along -x by the right face
    assert x[2] == pytest.approx(DT * om_ref, rel=1e-12) and x[2] < 0


# 16 -----------------------------------------------------------------------------------------
def test_angle_wrap_across_pi():
    th0 = math.pi - 0.001
    x, _ = one([0, 0, th0, XT, -0.02, 0], [0.1, 0.0, 0])
    om = 0.02 * 0.1 / (C2 + XC**2 + 0.0004)  # counter-clockwise for y < 0
    assert x[2] == pytest.approx(th0 + DT * om - 2 * math.pi, abs=1e-14)
    assert -math.pi <= x[2] < -math.pi + 0.01
    unwrapped, _ = one([0, 0, th0, XT, -0.02, 0], [0.1, 0.0, 0], PAPER.replace(wrap_angle=False))
    assert unwrapped[2] == pytest.approx(th0 + DT * om, abs=1e-14)


# 17 -----------------------------------------------------------------------------------------
def test_p_y_clipped_at_face_edge():
    x, m = one([0, 0, 0, XT, 0.059, 0], [0.01, 0.1, 0])
    assert m == Mode.SLIDE_UP
    assert x[4] == A
    unclipped, _ = one([0, 0, 0, XT, 0.059, 0], [0.01, 0.1, 0], PAPER.replace(clip_py=False))
    assert unclipped[4] > A
    np.testing.assert_array_equal(x[:3], unclipped[:3])  # the block used the pre-step p_y


# 18 -----------------------------------------------------------------------------------------
def test_multi_step_straight_and_arc():
    x = T([[0.0, 0.0, 0.0, XT, 0.0, 0]])
    u = T([[0.1, 0.0, 0]])
    for _ in range(40):
        x = step(x, u, PAPER)
    np.testing.assert_allclose(x[0].numpy(), [0.1, 0, 0, XT, 0, 0], atol=1e-14)
    # off-centre sticking: constant body twist; Euler gives s_N = dt v_F sum_j e^{i j alpha}
    y, n = 0.02, 40
    d = C2 + XC**2 + y * y
    vf = complex((C2 + XC**2) / d * 0.1, XC * y / d * 0.1)
    alpha = DT * (-y * 0.1 / d)
    s_n = DT * vf * (1 - cmath.exp(1j * n * alpha)) / (1 - cmath.exp(1j * alpha))
    x = T([[0.0, 0.0, 0.0, XT, y, 0]])
    for _ in range(n):
        x = step(x, u, PAPER)
    np.testing.assert_allclose(x[0].numpy(), [s_n.real, s_n.imag, n * alpha, XT, y, 0], atol=1e-12)
    assert n * alpha == pytest.approx(-0.327445 * 1.0, abs=1e-6)


# 19 -----------------------------------------------------------------------------------------
def test_rotation_equivariance():
    for y, v_t in [(0.0, 0.0), (0.015, 0.03), (-0.04, -0.02), (0.05, 0.1)]:
        x0, m0 = one([0.1, -0.2, 0.0, XT, y, 1], [0.07, v_t, 1])
        x1, m1 = one([0.1, -0.2, 0.7, XT, y, 1], [0.07, v_t, 1])
        assert m0 == m1
        np.testing.assert_allclose(
            x1[:2] - [0.1, -0.2], rot(0.7) @ (x0[:2] - [0.1, -0.2]), atol=1e-16
        )
        assert x1[2] - 0.7 == pytest.approx(x0[2], abs=1e-15)
        np.testing.assert_array_equal(x1[3:], x0[3:])


# 20 -----------------------------------------------------------------------------------------
def test_face_symmetry():
    base, _ = one([0, 0, 0, XT, 0.02, 0], [0.09, 0.04, 0])
    for k in range(1, 4):
        xk, _ = one([0, 0, 0, XT, 0.02, k], [0.09, 0.04, k])
        np.testing.assert_allclose(xk[:2], rot(k * math.pi / 2) @ base[:2], atol=1e-17)
        assert xk[2] == base[2] and xk[4] == base[4]


# 21 -----------------------------------------------------------------------------------------
def test_frictionless_pusher():
    p0 = PAPER.replace(mu_p=0.0)
    for y in (0.0, 0.02, -0.035):
        gt, gb = cone_slopes(T([y]), p0)
        assert float(gt[0]) == pytest.approx(float(gb[0]), abs=1e-15)
        for v_t in (0.01, -0.01):
            rates, m = derivatives(T([[0, 0, 0, XT, y, 0]]), T([[0.05, v_t, 0]]), p0)
            assert Mode(int(m[0])) in (Mode.SLIDE_UP, Mode.SLIDE_DOWN)
            # the force is normal, so the block's linear velocity is along the face normal
            assert abs(float(rates[0, 1])) < 1e-17
            assert float(rates[0, 0]) > 0


# 22 -----------------------------------------------------------------------------------------
def test_kinematic_consistency_in_sticking():
    g = torch.Generator().manual_seed(0)
    n = 200
    y = (torch.rand(n, generator=g, dtype=F64) - 0.5) * 0.05
    th = (torch.rand(n, generator=g, dtype=F64) - 0.5) * 6
    k = torch.randint(0, 4, (n,), generator=g).to(F64)
    gt, gb = cone_slopes(y, PAPER)
    v_n = 0.01 + 0.09 * torch.rand(n, generator=g, dtype=F64)
    v_t = (gb + (gt - gb) * torch.rand(n, generator=g, dtype=F64)) * v_n
    st = torch.stack(
        [
            torch.zeros(n, dtype=F64),
            torch.zeros(n, dtype=F64),
            th,
            torch.full((n,), XT, dtype=F64),
            y,
            k,
        ],
        1,
    )
    rates, m = derivatives(st, torch.stack([v_n, v_t, k], 1), PAPER)
    assert bool((m == Mode.STICK).all())
    phi = th + k * math.pi / 2
    # back to the face frame: v_F = R(-phi) s_dot; contact point velocity v_F + omega z x r
    vx = torch.cos(phi) * rates[:, 0] + torch.sin(phi) * rates[:, 1]
    vy = -torch.sin(phi) * rates[:, 0] + torch.cos(phi) * rates[:, 1]
    om = rates[:, 2]
    torch.testing.assert_close(vx - om * y, v_n, rtol=0, atol=1e-15)
    torch.testing.assert_close(vy + om * XC, v_t, rtol=0, atol=1e-15)
    assert bool((rates[:, 3:] == 0).all())


# 23 -----------------------------------------------------------------------------------------
def test_euler_consistency_order_dt2():
    x0 = T([[0.05, 0.1, 0.4, XT, 0.02, 3]])
    u = T([[0.1, 0.01, 3]])

    def gap(dt):
        p1, p2 = PAPER.replace(dt=dt), PAPER.replace(dt=dt / 2)
        return float((step(x0, u, p1) - step(step(x0, u, p2), u, p2)).abs().max())

    g1, g2 = gap(0.05), gap(0.025)
    assert 0 < g1 < 0.05**2 and 0 < g2
    assert g1 / g2 == pytest.approx(4.0, rel=0.05)  # second order in dt


# 24 -----------------------------------------------------------------------------------------
def test_pusher_world_position():
    st = T([[0.1, 0.2, 0.0, XT, 0.01, k] for k in range(4)])
    np.testing.assert_allclose(
        pusher_world_position(st, PAPER).numpy(),
        [[0.035, 0.21], [0.09, 0.135], [0.165, 0.19], [0.11, 0.265]],
        atol=1e-16,
    )
    st = T([[0.1, 0.2, 0.3, XT, 0.01, k] for k in range(4)])
    got = pusher_world_position(st, PAPER).numpy()
    for k in range(4):
        np.testing.assert_allclose(
            got[k], [0.1, 0.2] + rot(0.3 + k * math.pi / 2) @ [XT, 0.01], atol=1e-16
        )


# 32 -----------------------------------------------------------------------------------------
def test_ground_friction_changes_nothing():
    g = torch.Generator().manual_seed(1)
    n = 64
    st = torch.stack(
        [
            torch.rand(n, generator=g, dtype=F64) - 0.5,
            torch.rand(n, generator=g, dtype=F64) - 0.5,
            (torch.rand(n, generator=g, dtype=F64) - 0.5) * 6,
            torch.full((n,), XT, dtype=F64),
            (torch.rand(n, generator=g, dtype=F64) - 0.5) * 0.12,
            torch.randint(0, 4, (n,), generator=g).to(F64),
        ],
        1,
    )
    u = torch.stack(
        [
            torch.rand(n, generator=g, dtype=F64) * 0.1,
            (torch.rand(n, generator=g, dtype=F64) - 0.5) * 0.2,
            torch.randint(0, 4, (n,), generator=g).to(F64),
        ],
        1,
    )
    other = PAPER.replace(mu_g=0.9)
    assert other.c == PAPER.c
    torch.testing.assert_close(step(st, u, other), step(st, u, PAPER), rtol=0, atol=0)
    torch.testing.assert_close(mode(st, u, other), mode(st, u, PAPER))
