"""Independent per-sample reference of the pusher-slider step (numpy, loops; tests only).

It does not use the Q matrix or the cone-slope formulas of the library. It solves the
ellipsoidal limit-surface relation directly: a contact force f gives the twist
``v = f``, ``omega = (r x f) / c^2`` (up to a common scale), so the contact point moves with
``u = A f`` where ``A = [[1 + y^2/c^2, -x y/c^2], [-x y/c^2, 1 + x^2/c^2]]``. Sticking solves
``A f = (v_n, v_t)``; a motion-cone edge is ``f ∝ (1, +-mu)`` scaled so that ``u_n = v_n``.
"""

from __future__ import annotations

import math

import numpy as np


def contact_matrix(x: float, y: float, c: float) -> np.ndarray:
    c2 = c * c
    return np.array([[1 + y * y / c2, -x * y / c2], [-x * y / c2, 1 + x * x / c2]])


def twist_from_force(f: np.ndarray, x: float, y: float, c: float) -> tuple[np.ndarray, float]:
    """Twist (linear velocity of the pressure centre, omega) for a contact force at (x, y)."""
    return np.array(f, dtype=float), (x * f[1] - y * f[0]) / (c * c)


def edge_slope(x: float, y: float, c: float, mu: float, sign: int) -> float:
    """Slope u_t / u_n of the contact point under the cone-edge force (1, sign * mu)."""
    u = contact_matrix(x, y, c) @ np.array([1.0, sign * mu])
    return u[1] / u[0]


def rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def ref_local(
    v_n: float,
    v_t: float,
    y: float,
    *,
    x_c: float,
    c: float,
    mu: float,
    rho_f: tuple[float, float] = (0.0, 0.0),
) -> tuple[str, np.ndarray, float, float]:
    """Mode, centre velocity in the face frame, omega and p_y rate for a touching pusher.

    ``rho_f`` is the centre of pressure in the face frame (weighted block).
    """
    if v_n <= 0:
        return "free", np.zeros(2), 0.0, v_t
    x, yy = x_c - rho_f[0], y - rho_f[1]
    g_top = edge_slope(x, yy, c, mu, +1)
    g_bot = edge_slope(x, yy, c, mu, -1)
    lo, hi = min(g_top, g_bot), max(g_top, g_bot)
    a_mat = contact_matrix(x, yy, c)
    if lo * v_n <= v_t <= hi * v_n:
        f = np.linalg.solve(a_mat, np.array([v_n, v_t]))
        name, p_y_dot = "stick", 0.0
    else:
        sign = 1 if v_t > hi * v_n else -1
        f = np.array([1.0, sign * mu])
        f = f * (v_n / (a_mat @ f)[0])
        u_t = (a_mat @ f)[1]
        name, p_y_dot = ("up" if sign > 0 else "down"), v_t - u_t
    v, om = twist_from_force(f, x, yy, c)
    v_centre = v + om * np.array([rho_f[1], -rho_f[0]])
    return name, v_centre, om, p_y_dot


def ref_step(
    state,
    action,
    *,
    a=0.06,
    r_p=0.005,
    mu=0.3,
    c=None,
    x_c=None,
    dt=0.025,
    rho=(0.0, 0.0),
    tol=1e-9,
    snap=True,
    wrap=True,
    clip=True,
    p_x_min=-0.1,
):
    """One explicit-Euler step of the spec, per sample."""
    c = (2 * a) * (math.sqrt(2) + math.log(1 + math.sqrt(2))) / 6 if c is None else c
    x_c = -a if x_c is None else x_c
    x_touch = -(a + r_p)
    sx, sy, th, px, py, _ = (float(v) for v in state)
    v_n, v_t, k = float(action[0]), float(action[1]), int(round(float(action[2])))
    beta = k * math.pi / 2
    if px >= x_touch - tol and v_n > 0:
        rho_f = rot(-beta) @ np.array(rho)
        name, v_f, om, pyd = ref_local(v_n, v_t, py, x_c=x_c, c=c, mu=mu, rho_f=tuple(rho_f))
        sdot = rot(th + beta) @ v_f
        pxd = 0.0
    else:
        name, sdot, om, pxd, pyd = "free", np.zeros(2), 0.0, v_n, v_t
    out = np.array(
        [sx + dt * sdot[0], sy + dt * sdot[1], th + dt * om, px + dt * pxd, py + dt * pyd, float(k)]
    )
    if wrap:
        out[2] = (out[2] + math.pi) % (2 * math.pi) - math.pi
    if snap:
        out[3] = min(max(out[3], p_x_min), x_touch)
    if clip:
        out[4] = min(max(out[4], -a), a)
    return out, name


def authors_step(
    state, action, *, a=0.06, r_p=0.005, mu=0.3, dt=0.025, tol=5e-3, q_uses_state_px=True
):
    """A transcription of the authors' ``pusher_slider_sys.dynamics`` for one sample.

    ``action`` is in our order ``(v_n, v_t, face)``. With ``q_uses_state_px`` the Q matrix uses
    the state's p_x, as the authors' code does; otherwise their constant contact x.
    """
    c = (2 * a) * (math.sqrt(2) + math.log(1 + math.sqrt(2))) / 6
    pxa = -a - r_p
    sx, sy, th, px, py, _ = (float(v) for v in state)
    vn, vt, k = float(action[0]), float(action[1]), float(action[2])
    gt = (mu * c**2 - pxa * py + mu * pxa**2) / (c**2 + py**2 - mu * pxa * py)
    gb = (-mu * c**2 - pxa * py - mu * pxa**2) / (c**2 + py**2 + mu * pxa * py)
    qx = px if q_uses_state_px else pxa
    q = np.array([[c**2 + qx**2, qx * py], [qx * py, c**2 + py**2]]) / (c**2 + qx**2 + py**2)
    d = c**2 + pxa**2 + py**2
    touch = abs(px - pxa) <= tol
    u = np.array([vn, vt])
    rt = rot(th)
    if touch and gb * vn <= vt <= gt * vn:
        f = np.concatenate([rt @ q @ u, [(-py * vn + pxa * vt) / d, 0.0, 0.0]])
    elif touch and vt > gt * vn:
        p2 = np.array([[1.0, 0.0], [gt, 0.0]])
        f = np.concatenate([rt @ q @ p2 @ u, [(-py + gt * pxa) / d * vn, 0.0, -gt * vn + vt]])
    elif touch and vt < gb * vn:
        p3 = np.array([[1.0, 0.0], [gb, 0.0]])
        f = np.concatenate([rt @ q @ p3 @ u, [(-py + gb * pxa) / d * vn, 0.0, -gb * vn + vt]])
    else:
        f = np.array([0.0, 0.0, 0.0, vn, vt])
    face_id = (k - 2.0) * (k < 2) + (k - 1.0) ** (k > 1)  # their remapping line, verbatim
    f[:2] = rot(abs(face_id - (-1)) * math.pi / 2) @ f[:2]
    nxt = np.array([sx, sy, th, px, py]) + f * dt
    return np.concatenate([nxt, [k]])


def authors_cost(state, action, next_state, *, sigma_p=0.005, sigma_t=0.01 * math.pi):
    """The authors' ``cost_func`` (consider_next_state=True) for one sample."""
    p1 = math.hypot(state[0], state[1])
    p2 = math.hypot(next_state[0], next_state[1])
    o1, o2 = abs(state[2]), abs(next_state[2])
    pos = 0.5 * (p1 + p2) / sigma_p
    ori = 0.5 * (o1 + o2) / sigma_t
    return 0.5 * pos + 0.5 * ori + float(round(state[5]) != round(action[2]))
