"""Hand-written baseline policy for the pushing task (to compare learned policies against).

"Push the centre of the face that faces the goal": each step, pick the face whose push
direction points the block best toward the origin (with hysteresis), approach it at full
normal speed while centring the pusher, then push with a small tangential component that turns
the push direction toward the goal. It controls position only; the final orientation is
whatever the pushing leaves, so it rarely meets the 15 degree tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..systems.pusher_slider.dynamics import check_states, cone_slopes
from ..systems.pusher_slider.params import PAPER, PusherSliderParams

__all__ = ["CentrePushBaseline"]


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
