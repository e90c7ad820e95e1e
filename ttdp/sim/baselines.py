"""Hand-written baseline policy for the pushing task (to compare learned policies against).

"Push the centre of the face that faces the goal": each step, pick the face whose push
direction points the block best toward the origin (with hysteresis), approach it at full
normal speed while centring the pusher, then push with a small tangential component that turns
the push direction toward the goal. It controls position only; the final orientation is
whatever the pushing leaves, so it rarely meets the 15 degree tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..systems.pusher_slider.dynamics import check_states, cone_slopes, face_rotation, wrap_angle
from ..systems.pusher_slider.params import PAPER, PusherSliderParams

__all__ = ["CentrePushBaseline", "FeedbackPushBaseline"]


@dataclass(frozen=True)
class CentrePushBaseline:
    """Baseline ``policy(states (N, 6)) -> actions (N, 3)``.

    Attributes:
        params: model parameters (speed bounds, geometry, dt).
        heading_gain: tangential speed per unit normal speed per rad of heading error.
        cone_margin: fraction of the motion cone used by the tangential command (< 1 sticks).
        switch_margin: a different face is chosen only if its alignment cosine beats the current
            face's by this much (hysteresis against chattering).
        stop_radius: the pusher stops (v = 0) once ``||(s_x, s_y)||`` is below this [m].
        slow_radius: the normal speed ramps down linearly inside this distance [m].
    """

    params: PusherSliderParams = PAPER
    heading_gain: float = 1.0
    cone_margin: float = 0.8
    switch_margin: float = 0.15
    stop_radius: float = 0.005
    slow_radius: float = 0.05

    def __call__(self, states: torch.Tensor) -> torch.Tensor:
        """Actions ``(N, 3)`` float ``[v_n, v_t, c_n]`` for states ``(N, 6)``."""
        p = self.params
        x = check_states(states)
        s = x[:, :2]
        dist = torch.linalg.vector_norm(s, dim=1)
        goal_dir = -s / dist.clamp_min(1e-12).unsqueeze(1)
        # world push direction of face k: R(theta + beta_k) (1, 0)
        beta = torch.arange(4, device=x.device, dtype=x.dtype) * (torch.pi / 2)
        phi = x[:, 2:3] + beta  # (N, 4)
        align = torch.cos(phi) * goal_dir[:, :1] + torch.sin(phi) * goal_dir[:, 1:]
        cur = x[:, 5].round().long()
        best = align.argmax(dim=1)
        best_align = align.gather(1, best[:, None]).squeeze(1)
        keep = align.gather(1, cur[:, None]).squeeze(1) >= best_align - self.switch_margin
        face = torch.where(keep, cur, best)

        phi_k = phi.gather(1, face[:, None]).squeeze(1)
        # signed angle from the push direction to the goal direction (CCW positive)
        cross = torch.cos(phi_k) * goal_dir[:, 1] - torch.sin(phi_k) * goal_dir[:, 0]
        dot = torch.cos(phi_k) * goal_dir[:, 0] + torch.sin(phi_k) * goal_dir[:, 1]
        err = torch.atan2(cross, dot)

        v_lo, v_hi = p.v_n_bounds
        t_lo, t_hi = p.v_t_bounds
        speed = (v_hi * (dist / self.slow_radius)).clamp(max=v_hi)
        touching = x[:, 3] >= p.x_touch - max(p.contact_tol, 1e-12)
        # approach: full speed, centre the pusher on the face while separated (free mode)
        v_n = torch.where(touching, speed, torch.full_like(speed, v_hi))
        v_t_free = (-x[:, 4] / p.dt).clamp(t_lo, t_hi)
        # pushing: turning the block CCW (omega > 0) needs v_t < 0 because x_c < 0
        g_t, g_b = cone_slopes(x[:, 4], p, face)
        v_t_push = -self.heading_gain * err * v_n
        v_t_push = torch.maximum(
            torch.minimum(v_t_push, self.cone_margin * g_t * v_n), self.cone_margin * g_b * v_n
        )
        v_t = torch.where(touching, v_t_push, v_t_free).clamp(t_lo, t_hi)
        stop = dist <= self.stop_radius
        v_n = torch.where(stop, torch.zeros_like(v_n), v_n).clamp(v_lo, v_hi)
        v_t = torch.where(stop, torch.zeros_like(v_t), v_t)
        face = torch.where(stop, cur, face)
        return torch.stack([v_n, v_t, face.to(x.dtype)], dim=1)


def _edge_excess(s: torch.Tensor, p: PusherSliderParams, margin: float) -> torch.Tensor:
    """``(N, 2)`` depth [m] of the block centres ``s (N, 2)`` in the outer band of width
    ``margin`` of the block domain, per axis (0 farther inside)."""
    lo = torch.tensor([p.s_x_bounds[0], p.s_y_bounds[0]], dtype=s.dtype, device=s.device)
    hi = torch.tensor([p.s_x_bounds[1], p.s_y_bounds[1]], dtype=s.dtype, device=s.device)
    return torch.relu(torch.maximum(lo + margin - s, s - (hi - margin)))


@dataclass(frozen=True)
class FeedbackPushBaseline:
    """Full-state feedback pushing controller ``policy(states (N, 6)) -> actions (N, 3)``.

    Two phases, chosen per state (no memory beyond the state itself), turning first because
    the angle dominates the paper's reward:

    1. *rotate* (``|wrap(s_theta)| > theta_enter``): put the pusher at ``p_y = +-rotate_py``
       (sign of the angle error; moved with ``v_n = 0``, which leaves the block still) and push
       inside the motion cone so that the block turns toward ``s_theta = 0`` on a small circle.
       All four faces turn the block the same way at the same ``p_y``, and their translations
       point in four directions 90 degrees apart, so the face is switched to the one that moves
       the block toward the goal whenever the current one moves it away (and the block is
       farther than ``rotate_band`` from the goal): far from the goal the block drifts toward it
       while turning, near it the block turns nearly in place. The pusher's ``p_y`` doubles as
       the phase memory: the rotation goes on down to ``theta_done`` while it is off-centre.
    2. *place* (angle done): pure normal pushes at ``p_y = 0`` along the body axes (they do not
       turn the block), each on the face whose push direction has the largest component of the
       remaining offset, with ``v_n`` sized so that the step lands on the goal component; stop
       once ``||(s_x, s_y)|| <= stop_radius``.

    With a finite ``translate_radius`` a *translate* phase comes first outside that distance:
    steered centre pushes toward the goal on the best-aligned face (as
    :class:`CentrePushBaseline`, with an edge guard); it reaches the goal sooner but earns a
    lower discounted return, since the angle is corrected last.

    Attributes:
        params: model parameters (speed bounds, geometry, dt).
        heading_gain: translate: tangential speed per unit normal speed per rad of heading error.
        cone_margin: translate: fraction of the motion cone used by the steering (< 1 sticks).
        switch_margin: translate: alignment-cosine margin a new face must win by (hysteresis).
        translate_radius: translate first while ``||(s_x, s_y)||`` exceeds this [m] (inf: never).
        rotate_py: rotate: contact offset ``|p_y|`` of the turning push [m].
        rotate_cone: rotate: position of ``v_t / v_n`` in the cone, 0 = the edge that turns least,
            1 = the edge that turns most (< 1 sticks).
        rotate_band: rotate: within this distance of the goal the face is kept [m].
        theta_enter: rotate when ``|wrap(s_theta)|`` exceeds this [rad] (pusher centred).
        theta_done: keep rotating while ``|wrap(s_theta)|`` exceeds this [rad] (pusher off-centre).
        theta_slow: rotate: the normal speed ramps down linearly below this angle error [rad].
        rotate_min_speed: rotate: lowest fraction of the top speed in that ramp.
        edge_margin: width of the outer band of the domain where a push must not move the block
            further out; a face that would is replaced by the one best aligned with the goal [m].
        py_tol: the pusher is relocated along the face when ``p_y`` is off its target by more [m].
        place_tol: place: a face keeps pushing while its offset component exceeds this [m].
        stop_radius: place: the pusher stops (v = 0) once ``||(s_x, s_y)||`` is below this [m].

    The controller's contact model is the nominal block's (uniform pressure); on a weighted
    block it runs as plain feedback with that model error.
    """

    params: PusherSliderParams = PAPER
    heading_gain: float = 1.0
    cone_margin: float = 0.8
    switch_margin: float = 0.15
    translate_radius: float = math.inf
    rotate_py: float = 0.04
    rotate_cone: float = 0.8
    rotate_band: float = 0.005
    theta_enter: float = 0.05
    theta_done: float = 0.01
    theta_slow: float = 0.2
    rotate_min_speed: float = 0.05
    py_tol: float = 0.002
    edge_margin: float = 0.05
    place_tol: float = 0.0002
    stop_radius: float = 0.0005

    def __call__(self, states: torch.Tensor) -> torch.Tensor:
        """Actions ``(N, 3)`` float ``[v_n, v_t, c_n]`` for states ``(N, 6)``."""
        p = self.params
        x = check_states(states)
        s, theta, p_y = x[:, :2], wrap_angle(x[:, 2]), x[:, 4]
        cur = x[:, 5].round().long()
        dist = torch.linalg.vector_norm(s, dim=1)
        touching = x[:, 3] >= p.x_touch - max(p.contact_tol, 1e-12)
        v_hi, t_hi = p.v_n_bounds[1], min(-p.v_t_bounds[0], p.v_t_bounds[1])
        cs = torch.stack([torch.cos(theta), torch.sin(theta)], dim=1)
        g_t, g_b = cone_slopes(p_y, p, cur)

        near = dist <= self.translate_radius
        off_centre = p_y.abs() > 0.5 * self.rotate_py
        rotating = near & (
            (theta.abs() > self.theta_enter) | (off_centre & (theta.abs() > self.theta_done))
        )
        placing = near & ~rotating

        vn_t, vt_t, f_t = self._translate(s, dist, cs, p_y, cur, g_t, g_b)
        vn_r, vt_r, f_r = self._rotate(s, dist, cs, theta, p_y, cur, g_t, g_b)
        vn_p, vt_p, f_p = self._place(s, cs, cur)
        v_n = torch.where(rotating, vn_r, torch.where(placing, vn_p, vn_t))
        v_t = torch.where(rotating, vt_r, torch.where(placing, vt_p, vt_t))
        face = torch.where(rotating, f_r, torch.where(placing, f_p, f_t))

        # relocate the pusher along the face first: with v_n = 0 the step is free (block still);
        # a separated pusher approaches at full speed meanwhile
        py_goal = torch.where(rotating, torch.sign(theta) * self.rotate_py, torch.zeros_like(p_y))
        tol = torch.where(placing, torch.full_like(p_y, self.place_tol), self.py_tol)
        move = (py_goal - p_y).abs() > tol
        reloc_t = ((py_goal - p_y) / p.dt).clamp(-t_hi, t_hi)
        v_n = torch.where(move, torch.where(touching, torch.zeros_like(v_n), v_hi), v_n)
        v_t = torch.where(move, reloc_t, v_t)
        # a separated pusher first closes the gap (free mode: the block does not move)
        approach = ~touching & ~move
        v_n = torch.where(approach, v_hi, v_n)
        v_t = torch.where(approach, 0.0, v_t)
        stop = placing & (dist <= self.stop_radius)
        v_n = torch.where(stop, 0.0, v_n).clamp(*p.v_n_bounds)
        v_t = torch.where(stop, 0.0, v_t).clamp(*p.v_t_bounds)
        face = torch.where(stop, cur, face)
        return torch.stack([v_n, v_t, face.to(x.dtype)], dim=1)

    def _face_velocity(self, p_y, v_n, v_t, g_t, g_b):
        """Block velocity ``(N, 2)`` in the face frame for a touching push (nominal block):
        ``Q w`` with the contact velocity ``w`` clipped to the motion cone (sliding)."""
        xc, c2 = self.params.x_c, self.params.c**2
        w_t = torch.minimum(torch.maximum(v_t, g_b * v_n), g_t * v_n)
        d = c2 + xc * xc + p_y * p_y
        return torch.stack([((c2 + xc * xc) * v_n + xc * p_y * w_t) / d,
                            (xc * p_y * v_n + (c2 + p_y * p_y) * w_t) / d], dim=1)

    def _translate(self, s, dist, cs, p_y, cur, g_t, g_b):
        """Face-centre push toward the goal, steered inside the motion cone."""
        p = self.params
        goal = -s / dist.clamp_min(1e-12).unsqueeze(1)
        g_body = _rot_t(cs, goal)  # goal direction in the body frame
        align = torch.stack([g_body[:, 0], g_body[:, 1], -g_body[:, 0], -g_body[:, 1]], dim=1)
        best = align.argmax(dim=1)
        keep = align.gather(1, cur[:, None]).squeeze(1) >= (
            align.gather(1, best[:, None]).squeeze(1) - self.switch_margin
        )
        face = torch.where(keep, cur, best)
        g_face = _rot_k(g_body, -face)  # goal direction in the frame of the chosen face
        err = torch.atan2(g_face[:, 1], g_face[:, 0])
        v_n = torch.full_like(dist, p.v_n_bounds[1])
        # turning the block CCW (omega > 0) needs v_t < 0 because x_c < 0
        v_t = -self.heading_gain * err * v_n
        v_t = torch.maximum(torch.minimum(v_t, self.cone_margin * g_t * v_n),
                            self.cone_margin * g_b * v_n)
        # edge guard: steering sends the block up to ~60 degrees off the goal direction; where
        # that would carry it further into the outer band of the domain, push straight on the
        # best-aligned face instead (within 45 degrees of the goal, so never outward)
        vel = _rot(cs, _rot_k(self._face_velocity(p_y, v_n, v_t, g_t, g_b), face))
        nxt = s + p.dt * vel
        band = self.edge_margin
        unsafe = (_edge_excess(nxt, p, band) > _edge_excess(s, p, band)).any(dim=1)
        face = torch.where(unsafe, best, face)
        v_t = torch.where(unsafe, 0.0, v_t)
        return v_n, v_t, face

    def _rotate(self, s, dist, cs, theta, p_y, cur, g_t, g_b):
        """Off-centre push that turns the block toward 0; the face keeps it near the goal."""
        p = self.params
        t_hi = min(-p.v_t_bounds[0], p.v_t_bounds[1])
        # y > 0 turns the block clockwise; more v_t turns it faster there (and the mirror for y < 0)
        mid, half = 0.5 * (g_t + g_b), 0.5 * (g_t - g_b)
        ratio = mid + torch.sign(p_y) * (2.0 * self.rotate_cone - 1.0) * half
        frac = (theta.abs() / self.theta_slow).clamp(self.rotate_min_speed, 1.0)
        v_n = p.v_n_bounds[1] * frac
        v_n = torch.minimum(v_n, t_hi / ratio.abs().clamp_min(1e-12))  # keep v_t in its bounds
        v_t = ratio * v_n
        # at the same contact, the four faces turn the block alike and translate it in four
        # directions 90 degrees apart (face k: the face-0 velocity rotated by k pi / 2)
        u = _rot(cs, self._face_velocity(p_y, v_n, v_t, g_t, g_b))
        vel = torch.stack([u, _perp(u), -u, -_perp(u)], dim=1)  # (N, 4, 2) world
        toward = -(vel * s[:, None, :]).sum(dim=2)  # approach speed to the goal
        best = toward.argmax(dim=1)
        keep = (dist <= self.rotate_band) | (toward.gather(1, cur[:, None]).squeeze(1) >= 0)
        face = torch.where(keep, cur, best)
        # edge guard (as in _translate): the best face moves within 45 degrees of the goal
        v_face = vel.gather(1, face[:, None, None].expand(-1, 1, 2)).squeeze(1)
        band = self.edge_margin
        nxt = s + p.dt * v_face
        unsafe = (_edge_excess(nxt, p, band) > _edge_excess(s, p, band)).any(dim=1)
        return v_n, v_t, torch.where(unsafe, best, face)

    def _place(self, s, cs, cur):
        """Pure normal push at the face centre along the body axis with the largest error."""
        p = self.params
        e = _rot_t(cs, -s)  # goal offset in the body frame
        comp = torch.stack([e[:, 0], e[:, 1], -e[:, 0], -e[:, 1]], dim=1)  # along face k's push
        best = comp.argmax(dim=1)
        keep = comp.gather(1, cur[:, None]).squeeze(1) > self.place_tol
        face = torch.where(keep, cur, best)
        along = comp.gather(1, face[:, None]).squeeze(1)
        v_n = (along / p.dt).clamp(0.0, p.v_n_bounds[1])  # lands on the goal component
        return v_n, torch.zeros_like(v_n), face


def _perp(v: torch.Tensor) -> torch.Tensor:
    """``(N, 2)`` vectors rotated by +90 degrees."""
    return torch.stack([-v[:, 1], v[:, 0]], dim=1)


def _rot(cs: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(theta) v`` for ``cs = (cos theta, sin theta)`` and ``v``, both ``(N, 2)``."""
    c, s = cs[:, 0], cs[:, 1]
    return torch.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], dim=1)


def _rot_t(cs: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``R(-theta) v`` for ``cs = (cos theta, sin theta)`` and ``v``, both ``(N, 2)``."""
    c, s = cs[:, 0], cs[:, 1]
    return torch.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], dim=1)


def _rot_k(v: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """``R(k pi / 2) v`` (exact) for ``v (N, 2)`` and integer ``k (N,)``."""
    c, s = face_rotation(torch.remainder(k, 4), v.dtype)
    return torch.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], dim=1)
