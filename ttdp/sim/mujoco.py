"""The pusher-slider in MuJoCo: a stepper for the evaluation rollouts (``mujoco`` extra).

:class:`MujocoSimulator` holds the full physics state of ``N`` episodes and advances the ones a
rollout asks for by one control step (``params.dt``) of ``k`` physics substeps with the pusher's
world velocity command held constant. It plugs into :func:`ttdp.sim.rollout` through its
``simulator`` argument, so episodes, the disturbance, termination and the metrics follow exactly
the protocol of the analytic model (:func:`rollout_mujoco`).

Conventions (the 6-d state of :mod:`ttdp.systems.pusher_slider` read from the physics):
``s_x, s_y`` are the block body's position, ``s_theta`` its yaw (wrapped), ``(p_x, p_y)`` the
pusher centre in the frame of the current face (``p_x`` reads ``x_touch`` while the pusher is
within 0.3 mm of the face or pressing into it: the contact is soft), and ``c_c`` the face of the
last action. A face
switch moves (teleports) the pusher to the new face with the same face-frame coordinates, a
small clearance off the face, and zero velocity, as the model's instantaneous switch does. The
pusher's workspace is that of the model: after every step a pusher that slipped past a corner
(``|p_y| > a``) or retreated below ``p_x_min`` is put back on the boundary of
``[p_x_min, x_touch] x [-a, a]``. Episodes are batched with ``mujoco.rollout`` (one thread).
A step in which the block is at rest and the pusher's straight path stays clear of the block
(more than 1 mm behind the face line) needs no physics: the pusher is moved by ``v dt`` and the
block left as it is (``MujocoConfig.skip_free_steps``; after reaching the goal most steps are
such, so this makes 50 s episodes several times cheaper).
"""

from __future__ import annotations

import math
import os

import numpy as np
import torch

from ..systems.angles import wrap_angle
from ..systems.pusher_slider.dynamics import Mode, check_states
from ..systems.pusher_slider.params import PusherSliderParams
from .mujoco_model import DEFAULT_CONFIG, MujocoConfig, build_mjcf, substeps

__all__ = ["MujocoSimulator", "rollout_mujoco", "open_loop", "require_mujoco"]

_COS_B = np.array([1.0, 0.0, -1.0, 0.0])
_SIN_B = np.array([0.0, 1.0, 0.0, -1.0])
_CONTACT_BAND = 3e-4  # pusher within 0.3 mm of the face counts as touching [m]
_STICK_TOL = 1e-4  # |delta p_y| per control step below this: sticking [m]
_FREE_MARGIN = 1e-3  # a pusher path this far off the face cannot touch the block [m]
_REST_LIN, _REST_ANG = 1e-4, 1e-3  # block speeds below these count as at rest [m/s, rad/s]


def require_mujoco():
    """Import and return the ``mujoco`` module, or raise a clear error without the extra.

    Sets ``MUJOCO_GL=egl`` first when unset: MuJoCo reads it once, at import, and rendering is
    headless here (``osmesa`` is the software alternative).
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
        import mujoco.rollout  # noqa: F401
    except ModuleNotFoundError as exc:  # pragma: no cover - only without the extra
        raise ModuleNotFoundError(
            "the MuJoCo backend needs the 'mujoco' extra: pip install -c constraints.txt "
            "-e '.[mujoco]'",
            name="mujoco",
        ) from exc
    return mujoco


def _wrap(t: np.ndarray) -> np.ndarray:
    return wrap_angle(torch.from_numpy(np.ascontiguousarray(t, dtype=np.float64))).numpy()


def _rot(c: np.ndarray, s: np.ndarray, x: np.ndarray, y: np.ndarray):
    return c * x - s * y, s * x + c * y


class MujocoSimulator:
    """Batched MuJoCo episodes of the pusher-slider (see the module docstring).

    Args:
        params: geometry, friction, load (the weighted block) and the control step ``dt``.
        config: MuJoCo modelling choices.

    Attributes:
        model: the ``MjModel`` (one block, one pusher).
        substeps: physics steps per control step; ``timestep = params.dt / substeps``.
        physics: ``(N, nstate)`` float64 full physics states after :meth:`reset`.
    """

    def __init__(self, params: PusherSliderParams, config: MujocoConfig = DEFAULT_CONFIG) -> None:
        mj = require_mujoco()
        self._mj = mj
        self.params, self.config = params, config
        self.substeps, self.timestep = substeps(params, config)
        self.model = mj.MjModel.from_xml_string(build_mjcf(params, config))
        self._data = mj.MjData(self.model)
        self._spec = mj.mjtState.mjSTATE_FULLPHYSICS
        self.nstate = mj.mj_stateSize(self.model, self._spec)
        nq = self.model.nq
        jb = self.model.joint("block0_free")
        self._qb = 1 + int(jb.qposadr[0])  # offsets into the state vector (time comes first)
        self._qp = 1 + int(self.model.joint("pusher0_x").qposadr[0])
        self._vb = 1 + nq + int(jb.dofadr[0])
        self._vp = 1 + nq + int(self.model.joint("pusher0_x").dofadr[0])
        # the integral actuators' activations (position targets) follow time, qpos and qvel
        self._ap = (1 + nq + self.model.nv + int(self.model.actuator("pusher0_ix").actadr[0])
                    if config.pusher_kp is not None else None)
        self._rest_z, self._rest_tilt = self._settle()
        self.physics = np.zeros((0, self.nstate))
        self._face = np.zeros(0, dtype=np.int64)
        self.steps_simulated = 0  # episode-steps run in MuJoCo / moved without physics
        self.steps_skipped = 0

    # ----- set-up -----------------------------------------------------------------------------
    def _settle(self) -> tuple[float, np.ndarray]:
        """Rest height and tilt of the block alone (0.3 s of physics, pusher far away)."""
        mj, m, d = self._mj, self.model, self._data
        mj.mj_resetData(m, d)
        d.qpos[self._qp - 1] = -0.5
        if self._ap is not None:
            d.act[self._ap - 1 - m.nq - m.nv] = -0.5
        for _ in range(int(round(0.3 / self.timestep))):
            mj.mj_step(m, d)
        q = d.qpos[self._qb - 1 + 3 : self._qb - 1 + 7].copy()
        yaw = 2.0 * math.atan2(q[3], q[0])  # remove the (tiny) yaw, keep the tilt
        inv = np.array([math.cos(yaw / 2), 0.0, 0.0, -math.sin(yaw / 2)])
        tilt = np.empty(4)
        mj.mju_mulQuat(tilt, inv, q)
        return float(d.qpos[self._qb - 1 + 2]), tilt

    def _block_quat(self, theta: np.ndarray) -> np.ndarray:
        w, z = np.cos(theta / 2), np.sin(theta / 2)
        t = self._rest_tilt  # yaw quaternion (w, 0, 0, z) times the rest tilt
        return np.stack(
            [w * t[0] - z * t[3], w * t[1] - z * t[2], w * t[2] + z * t[1], w * t[3] + z * t[0]],
            axis=1,
        )

    def _place(self, phys: np.ndarray, pose: np.ndarray) -> None:
        """Block at ``pose (M, 3)`` (at rest height, zero velocity)."""
        b = self._qb
        phys[:, b : b + 2] = pose[:, :2]
        phys[:, b + 2] = self._rest_z
        phys[:, b + 3 : b + 7] = self._block_quat(pose[:, 2])
        phys[:, self._vb : self._vb + 6] = 0.0

    def _put_pusher(
        self, phys: np.ndarray, face: np.ndarray, px: np.ndarray, py: np.ndarray,
        clearance: float = 0.0,
    ):  # fmt: skip
        """Pusher at face-frame ``(px, py)`` of ``face``, at least ``clearance`` off it, still."""
        p = self.params
        px = np.minimum(px, p.x_touch - clearance)
        sx, sy, th = self._pose(phys)
        c, s = np.cos(th), np.sin(th)
        fx, fy = _rot(_COS_B[face], _SIN_B[face], px, py)
        wx, wy = _rot(c, s, fx, fy)
        phys[:, self._qp] = sx + wx
        phys[:, self._qp + 1] = sy + wy
        phys[:, self._vp : self._vp + 2] = 0.0
        self._hold(phys)

    def _hold(self, phys: np.ndarray) -> None:
        """Integral servo targets at the pusher's position (no lag): after it is moved
        without physics."""
        if self._ap is not None:
            phys[:, self._ap : self._ap + 2] = phys[:, self._qp : self._qp + 2]

    # ----- read-out ---------------------------------------------------------------------------
    def _pose(self, phys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = self._qb
        q = phys[:, b + 3 : b + 7]
        yaw = np.arctan2(
            2.0 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1.0 - 2.0 * (q[:, 2] ** 2 + q[:, 3] ** 2)
        )
        return phys[:, b], phys[:, b + 1], yaw

    def _pusher_local(self, phys: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sx, sy, th = self._pose(phys)
        dx, dy = phys[:, self._qp] - sx, phys[:, self._qp + 1] - sy
        c, s = np.cos(th), np.sin(th)
        bx, by = _rot(c, -s, dx, dy)
        return _rot(_COS_B[face], -_SIN_B[face], bx, by)

    def _states(self, phys: np.ndarray, face: np.ndarray) -> np.ndarray:
        sx, sy, th = self._pose(phys)
        px, py = self._pusher_local(phys, face)
        xt = self.params.x_touch  # touching (soft contact, or the switch clearance) reads x_touch
        px = np.where(px >= xt - _CONTACT_BAND, xt, px)
        return np.stack([sx, sy, _wrap(th), px, py, face.astype(np.float64)], axis=1)

    def states(self) -> torch.Tensor:
        """``(N, 6)`` float64 states of all episodes ``[m, m, rad, m, m, face]``."""
        return torch.from_numpy(self._states(self.physics, self._face))

    # ----- the stepper protocol of ttdp.sim.rollout --------------------------------------------
    def reset(self, states: torch.Tensor) -> torch.Tensor:
        """Start ``N`` episodes at ``states (N, 6)``: block at rest, pusher still at ``(p_x,
        p_y)`` on face ``c_c`` (``p_x = x_touch``: just touching).

        Returns:
            ``(N, 6)`` the states read back from the physics, dtype/device of ``states``.
        """
        x = check_states(states)
        xn = x.detach().cpu().double().numpy()
        n = xn.shape[0]
        phys = np.zeros((n, self.nstate))
        init = np.empty(self.nstate)
        self._mj.mj_resetData(self.model, self._data)
        self._mj.mj_getState(self.model, self._data, init, self._spec)
        phys[:] = init
        self._place(phys, xn[:, :3])
        self._face = np.rint(xn[:, 5]).astype(np.int64)
        self._put_pusher(phys, self._face, xn[:, 3], xn[:, 4])
        self.physics = phys
        return self._out(self._states(phys, self._face), x)

    @staticmethod
    def _out(a: np.ndarray, like: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(a).to(device=like.device, dtype=like.dtype)

    def _ctrl(self, v: np.ndarray) -> np.ndarray:
        """``(M, nu)`` actuator inputs of world velocity commands ``v (M, 2)`` [m/s]: the
        velocity and the integral actuator of an axis take the same command."""
        return v if self._ap is None else np.concatenate([v, v], axis=1)

    def _free_steps(self, phys: np.ndarray, px0: np.ndarray, v_n: np.ndarray) -> np.ndarray:
        """Episodes whose step needs no physics: the block is at rest and the pusher's whole
        path lies in the half-plane ``x_F <= x_touch - margin`` of its face, which the block
        does not reach (start and end of the straight path are there, and it is convex)."""
        if not self.config.skip_free_steps:
            return np.zeros(phys.shape[0], dtype=bool)
        lim = self.params.x_touch - _FREE_MARGIN
        vb = phys[:, self._vb : self._vb + 6]
        rest = (np.abs(vb[:, :3]).max(axis=1) <= _REST_LIN) & (
            np.abs(vb[:, 3:]).max(axis=1) <= _REST_ANG
        )
        return rest & (px0 <= lim) & (px0 + self.params.dt * v_n <= lim)

    def step(
        self, index: torch.Tensor, states: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Advance episodes ``index (M,)`` by one control step under ``actions (M, 3)``.

        ``states`` (the rollout's copy) is only used for dtype and device: the physics is the
        state. Returns ``(next_states (M, 6), mode (M,) long)``; the mode is read from the
        pusher's motion on the face (:class:`~ttdp.systems.pusher_slider.Mode`: free when not
        touching at the end of the step, otherwise stick or slide by the change of ``p_y``).
        """
        p = self.params
        idx = index.detach().cpu().numpy().astype(np.int64)
        u = actions.detach().cpu().double().numpy()
        phys = self.physics[idx]
        old_face = self._face[idx]
        face = np.rint(u[:, 2]).astype(np.int64)
        sw = face != old_face
        if sw.any():  # teleport to the new face, same face-frame coordinates
            px, py = self._pusher_local(phys[sw], old_face[sw])
            sub = phys[sw]
            py = np.clip(py, -p.half_side, p.half_side)
            self._put_pusher(sub, face[sw], px, py, self.config.switch_clearance)
            phys[sw] = sub
        px0, py0 = self._pusher_local(phys, face)
        _, _, th = self._pose(phys)
        ang = th + np.arctan2(_SIN_B[face], _COS_B[face])
        vx, vy = _rot(np.cos(ang), np.sin(ang), u[:, 0], u[:, 1])
        ctrl = np.stack([vx, vy], axis=1)
        skip = self._free_steps(phys, px0, u[:, 0])
        if skip.any():  # clear of the block, which is at rest: the pusher just moves
            sub = phys[skip]
            sub[:, 0] += p.dt
            sub[:, self._qp : self._qp + 2] += p.dt * ctrl[skip]
            sub[:, self._vp : self._vp + 2] = ctrl[skip]
            sub[:, self._vb : self._vb + 6] = 0.0  # below the rest thresholds: at rest
            self._hold(sub)
            phys[skip] = sub
        run = ~skip
        if run.any():
            out, _ = self._mj.rollout.rollout(
                self.model, self._data, np.ascontiguousarray(phys[run]),
                np.repeat(self._ctrl(ctrl[run])[:, None, :], self.substeps, axis=1),
            )  # fmt: skip
            phys[run] = out[:, -1, :]
        self.steps_simulated += int(run.sum())
        self.steps_skipped += int(skip.sum())
        px, py = self._pusher_local(phys, face)
        off = (np.abs(py) > p.half_side) | (px < p.p_x_min)
        if off.any():  # keep the pusher in the model's workspace
            sub = phys[off]
            self._put_pusher(
                sub, face[off], np.maximum(px[off], p.p_x_min), np.clip(py[off], *p.p_y_bounds)
            )
            phys[off] = sub
            px, py = self._pusher_local(phys, face)
        self.physics[idx] = phys
        self._face[idx] = face
        touching = px >= p.x_touch - _CONTACT_BAND
        dpy = py - py0
        mode = np.where(
            ~touching | (u[:, 0] <= 0.0),
            int(Mode.FREE),
            np.where(
                np.abs(dpy) <= _STICK_TOL,
                int(Mode.STICK),
                np.where(dpy > 0, int(Mode.SLIDE_UP), int(Mode.SLIDE_DOWN)),
            ),
        )
        nxt = self._out(self._states(phys, face), states)
        return nxt, torch.from_numpy(mode.astype(np.int64)).to(states.device)

    def disturb(
        self, states: torch.Tensor, mask: torch.Tensor, q_dist: tuple[float, float, float],
        absolute: bool = False,
    ) -> torch.Tensor:  # fmt: skip
        """The external push of spec 7(c) on episodes ``mask (N,)``: block pose moved by (or
        to) ``q_dist`` and at rest, pusher knocked to ``p_x_min`` with ``p_y`` and the face kept.

        Returns:
            ``(N, 6)`` all episodes' states after it, dtype/device of ``states``.
        """
        m = mask.detach().cpu().numpy().astype(bool)
        if m.any():
            phys = self.physics[m]
            face = self._face[m]
            _, py = self._pusher_local(phys, face)
            sx, sy, th = self._pose(phys)
            q = np.asarray(q_dist, dtype=np.float64)
            if absolute:
                pose = np.broadcast_to(q, (phys.shape[0], 3)).copy()
            else:
                pose = np.stack([sx + q[0], sy + q[1], th + q[2]], axis=1)
            pose[:, 2] = _wrap(pose[:, 2])
            self._place(phys, pose)
            py = np.clip(py, *self.params.p_y_bounds)
            self._put_pusher(phys, face, np.full_like(py, self.params.p_x_min), py)
            self.physics[m] = phys
        return self._out(self._states(self.physics, self._face), states)


def rollout_mujoco(
    policy, init_states: torch.Tensor, params: PusherSliderParams,
    config: MujocoConfig = DEFAULT_CONFIG, **kwargs,
):  # fmt: skip
    """:func:`ttdp.sim.rollout` with MuJoCo as the simulator (same protocol and metrics).

    Args:
        policy: ``(M, 6) -> (M, 3)`` deterministic feedback law.
        init_states: ``(N, 6)`` float ``[m, m, rad, m, m, face]``.
        params: model parameters (geometry, friction, load, ``dt``).
        config: MuJoCo modelling choices.
        **kwargs: passed to :func:`ttdp.sim.rollout` (``n_steps``, ``record``, ``disturbance``).

    Returns:
        :class:`~ttdp.sim.RolloutResult`.
    """
    from ..systems.pusher_slider.rollout import rollout

    return rollout(policy, init_states, params, simulator=MujocoSimulator(params, config), **kwargs)


def open_loop(
    init_states: torch.Tensor, actions: torch.Tensor, params: PusherSliderParams,
    config: MujocoConfig = DEFAULT_CONFIG,
) -> torch.Tensor:  # fmt: skip
    """Open-loop pushes in MuJoCo.

    Args:
        init_states: ``(N, 6)`` float start states.
        actions: ``(T, N, 3)`` float actions ``[v_n, v_t, c_n]`` per control step.
        params: model parameters; config: modelling choices.

    Returns:
        ``(T + 1, N, 6)`` read-out states (not projected; the angle wrapped).
    """
    sim = MujocoSimulator(params, config)
    x = sim.reset(init_states)
    idx = torch.arange(x.shape[0])
    out = [x]
    for u in actions.unbind(0):
        x, _ = sim.step(idx, x, u)
        out.append(x)
    return torch.stack(out)
