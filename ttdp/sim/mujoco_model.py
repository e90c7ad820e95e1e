"""MJCF model of the pusher-slider for the MuJoCo cross-check (``mujoco`` extra).

The block is a free body whose box geom touches only the pusher; it stands on an ``n x n``
grid of small spheres at the cell centres of its base, because MuJoCo's plane-box collision
keeps at most four corner contacts, which would move the support friction to the corners and
change the limit surface (effective ``c = a sqrt(2)`` instead of the uniform-pressure value).
MuJoCo's soft contacts act like an elastic support, so an off-centre weight (a massive geom
fixed in the block body) loads the spheres roughly linearly, as the planar-pressure model of the
weighted block assumes. All contacts are explicit ``pair`` elements (``condim=3``): spheres with
the floor at ``mu_g``, pusher with the box at ``mu_p``; every geom has ``contype=conaffinity=0``,
so several blocks in one model (``n_blocks``) do not interact. The pusher is a vertical cylinder
on two world-aligned slide joints driven by ``velocity`` actuators; it has no vertical freedom
and no floor contact.

This module only writes XML text and needs no ``mujoco`` import.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validate import check_int, check_positive
from ..systems.pusher_slider.params import PusherSliderParams

__all__ = [
    "MujocoConfig", "DEFAULT_CONFIG", "support_points", "support_c", "substeps", "build_mjcf",
]


@dataclass(frozen=True)
class MujocoConfig:
    """Modelling choices of the MuJoCo pusher-slider. Lengths in m, masses in kg, times in s.

    Attributes:
        support_grid: ``n``: the block stands on ``n x n`` spheres at the base's cell centres.
        sphere_radius: radius of the support spheres.
        block_height: height of the block (box geom).
        block_mass: mass of the block (the quasi-static model does not depend on it).
        pusher_mass: mass of the pusher body.
        pusher_kv: velocity-actuator (damping) gain [N s/m]; its lag is ``pusher_mass / kv``.
            ``implicitfast`` integrates the servo's damping implicitly, which gives the pusher
            an effective mass of ``pusher_mass + kv h`` in the contact solve, so a stiff
            velocity servo turns an abrupt command change at the contact (a reversal of
            ``v_t``: a sudden slip) into a normal impulse that kicks the block far ahead of the
            pusher. With 2000 N s/m alone (4 kg effective) closed-loop episodes of the
            ``quick`` policy kicked the block past 0.2 m/s (the pusher's top speed is 0.14 m/s)
            in 178 of 200 episodes, up to 1.25 m/s and out of the domain; at 200 N s/m in none
            (``docs/mujoco.md``).
        pusher_kp: gain [N/m] of the integral part of the servo (``None``: none): an
            ``intvelocity`` actuator per axis pulls the pusher toward the integral of its
            velocity command, so the soft ``kv`` does not leave a speed error under load
            (``F / kv``: 5 mm/s at the nominal 1 N, 20 mm/s with the weighted block) but a
            constant position lag ``F / kp`` (0.2 mm, 0.8 mm).
        pusher_height: height of the pusher's contact above the floor (low, to avoid tipping).
        max_timestep: upper bound of the physics step; the step is ``dt / ceil(dt / max)`` so a
            control step is a whole number of substeps.
        timeconst: ``solref`` time constant of every contact (``>= 2`` physics steps).
        dampratio: ``solref`` damping ratio.
        solimp: ``(d0, dwidth, width)`` of ``solimp`` (MuJoCo's last two entries default).
        impratio: frictional-to-normal impedance ratio (higher: stiffer friction, less creep).
        noslip_iterations: MuJoCo's noslip post-solver iterations (0: off).
        switch_clearance: gap left between pusher and face when it is moved to another face.
        weight_height: height of the weight's centre above the block's top face.
        skip_free_steps: move the pusher without physics in steps where it cannot touch the
            block and the block is at rest (see :mod:`ttdp.sim.mujoco`).
    """

    support_grid: int = 7
    sphere_radius: float = 0.0015
    block_height: float = 0.045
    block_mass: float = 0.3
    pusher_mass: float = 0.1
    pusher_kv: float = 200.0
    pusher_kp: float | None = 5000.0
    pusher_height: float = 0.012
    max_timestep: float = 0.002
    timeconst: float = 0.004
    dampratio: float = 1.0
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    impratio: float = 10.0
    noslip_iterations: int = 0
    switch_clearance: float = 5e-5
    weight_height: float = 0.015
    skip_free_steps: bool = True

    def __post_init__(self) -> None:
        check_int("support_grid", self.support_grid, minimum=1)
        for name in (
            "sphere_radius", "block_height", "block_mass", "pusher_mass", "pusher_kv",
            "pusher_height", "max_timestep", "timeconst", "dampratio", "impratio",
            "weight_height",
        ):  # fmt: skip
            check_positive(name, getattr(self, name))
        if self.pusher_kp is not None:
            check_positive("pusher_kp", self.pusher_kp)
        check_positive("switch_clearance", self.switch_clearance, allow_zero=True)
        check_int("noslip_iterations", self.noslip_iterations, minimum=0)
        if len(tuple(self.solimp)) != 3:
            raise ValueError(f"argument 'solimp': expected (d0, dwidth, width), got {self.solimp}")
        if self.pusher_height >= self.block_height:
            raise ValueError(
                f"argument 'pusher_height': expected < block_height = {self.block_height}, "
                f"got {self.pusher_height}"
            )


DEFAULT_CONFIG = MujocoConfig()
"""The defaults: 7 x 7 support spheres, physics step <= 2 ms, contact time constant 4 ms."""


def substeps(params: PusherSliderParams, config: MujocoConfig) -> tuple[int, float]:
    """``(k, h)``: physics substeps per control step and the physics step ``h = dt / k`` [s]."""
    k = max(1, math.ceil(params.dt / config.max_timestep - 1e-9))
    h = params.dt / k
    if config.timeconst < 2.0 * h - 1e-15:
        raise ValueError(
            f"argument 'timeconst': MuJoCo needs timeconst >= 2 timesteps = {2 * h:.4g} s, "
            f"got {config.timeconst}"
        )
    return k, h


def support_points(half_side: float, n: int) -> list[tuple[float, float]]:
    """Body-frame ``(x, y)`` [m] of the ``n x n`` cell centres of a square of half side ``a``."""
    cell = 2.0 * half_side / n
    cs = [-half_side + cell * (i + 0.5) for i in range(n)]
    return [(x, y) for y in cs for x in cs]


def support_c(half_side: float, n: int) -> float:
    """Limit-surface length of equal loads on the ``n x n`` support grid: the mean distance of
    the points from the centre [m] (0.04547 m for ``n = 7``, ``a = 0.06``; the uniform-pressure
    value 0.04591 m is the limit ``n -> inf``)."""
    pts = support_points(half_side, n)
    return sum(math.hypot(x, y) for x, y in pts) / len(pts)


def _f(v: float) -> str:
    return f"{v:.9g}"


def _v(*vals: float) -> str:
    return " ".join(_f(v) for v in vals)


def build_mjcf(
    params: PusherSliderParams, config: MujocoConfig = DEFAULT_CONFIG, n_blocks: int = 1
) -> str:
    """MJCF text of ``n_blocks`` independent block + pusher pairs on one floor.

    Names: block body ``block{i}`` (free joint ``block{i}_free``), pusher joints
    ``pusher{i}_x`` / ``pusher{i}_y`` with velocity actuators ``pusher{i}_vx`` / ``pusher{i}_vy``
    and, with ``config.pusher_kp``, integral actuators ``pusher{i}_ix`` / ``pusher{i}_iy``
    (actuators ``k i .. k i + k - 1`` in that order, ``k`` = 2 or 4; all take the same world
    velocity command per axis, and an integral actuator's activation is its position target).
    The weighted block of ``params``
    (``params.weighted``) carries a box of ``load_mass_ratio * block_mass`` at
    ``load_offset`` on its top face.

    Args:
        params: geometry, friction (``mu_p``, ``mu_g``), load and ``dt``.
        config: modelling choices.
        n_blocks: number of independent copies (batching several episodes in one model).

    Returns:
        The XML string.
    """
    check_int("n_blocks", n_blocks, minimum=1)
    _, h = substeps(params, config)
    a, c = params.half_side, config
    hz = c.block_height / 2.0
    z0 = hz + c.sphere_radius  # block centre height when the spheres just touch the floor
    solref = _v(c.timeconst, c.dampratio)
    solimp = _v(*c.solimp)
    ctrl = 10.0 * max(abs(v) for v in (*params.v_n_bounds, *params.v_t_bounds))
    pts = support_points(a, c.support_grid)
    ps_h = c.pusher_height - z0  # pusher centre height relative to the block's rest height
    reach = 1.0 + max(abs(v) for v in (*params.s_x_bounds, *params.s_y_bounds))  # pusher range
    bodies, pairs, acts = [], [], []
    for i in range(n_blocks):
        geoms = [
            f'<geom name="block{i}_box" type="box" size="{_v(a, a, hz)}" mass="{_f(c.block_mass)}"'
            f' contype="0" conaffinity="0" rgba="0.85 0.55 0.2 1"/>'
        ]
        for j, (x, y) in enumerate(pts):
            geoms.append(
                f'<geom name="block{i}_s{j}" type="sphere" size="{_f(c.sphere_radius)}" '
                f'pos="{_v(x, y, -hz)}" mass="0" contype="0" conaffinity="0" group="3"/>'
            )
            pairs.append(
                f'<pair geom1="floor" geom2="block{i}_s{j}" condim="3" '
                f'friction="{_v(params.mu_g, params.mu_g)}" solref="{solref}" solimp="{solimp}"/>'
            )
        if params.weighted or params.load_offset != (0.0, 0.0):
            dx, dy = params.load_offset
            wm = params.load_mass_ratio * c.block_mass
            geoms.append(
                f'<geom name="block{i}_load" type="box" size="{_v(0.01, 0.01, 0.01)}" '
                f'pos="{_v(dx, dy, hz + c.weight_height)}" mass="{_f(wm)}" contype="0" '
                f'conaffinity="0" rgba="0.3 0.3 0.35 1"/>'
            )
        bodies.append(
            f'<body name="block{i}" pos="{_v(0, 0, z0)}"><freejoint name="block{i}_free"/>'
            + "".join(geoms)
            + "</body>"
        )
        bodies.append(
            f'<body name="pusher{i}" pos="{_v(0, 0, z0)}">'
            f'<joint name="pusher{i}_x" type="slide" axis="1 0 0" damping="0"/>'
            f'<joint name="pusher{i}_y" type="slide" axis="0 1 0" damping="0"/>'
            f'<geom name="pusher{i}_tip" type="cylinder" size="{_v(params.pusher_radius, 0.004)}"'
            f' pos="{_v(0, 0, ps_h)}" mass="{_f(c.pusher_mass)}" contype="0" conaffinity="0" '
            f'rgba="0.2 0.4 0.9 1"/></body>'
        )
        pairs.append(
            f'<pair geom1="pusher{i}_tip" geom2="block{i}_box" condim="3" '
            f'friction="{_v(params.mu_p, params.mu_p)}" solref="{solref}" solimp="{solimp}"/>'
        )
        for ax in ("x", "y"):
            acts.append(
                f'<velocity name="pusher{i}_v{ax}" joint="pusher{i}_{ax}" kv="{_f(c.pusher_kv)}" '
                f'ctrlrange="{_v(-ctrl, ctrl)}"/>'
            )
        if c.pusher_kp is not None:
            for ax in ("x", "y"):
                acts.append(
                    f'<intvelocity name="pusher{i}_i{ax}" joint="pusher{i}_{ax}" '
                    f'kp="{_f(c.pusher_kp)}" ctrlrange="{_v(-ctrl, ctrl)}" '
                    f'actrange="{_v(-reach, reach)}"/>'
                )
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    half = 0.5 * max(x1 - x0, y1 - y0) + 0.3
    return (
        '<mujoco model="pusher_slider">'
        f'<option timestep="{_f(h)}" integrator="implicitfast" cone="elliptic" '
        f'impratio="{_f(c.impratio)}" solver="Newton" tolerance="1e-10" iterations="100" '
        f'noslip_iterations="{c.noslip_iterations}"/>'
        '<visual><global offwidth="640" offheight="640"/>'
        '<headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/></visual>'
        '<asset><texture name="grid" type="2d" builtin="checker" width="256" height="256" '
        'rgb1="0.62 0.62 0.64" rgb2="0.55 0.55 0.57"/>'
        '<material name="grid" texture="grid" texrepeat="10 10"/></asset>'
        "<worldbody>"
        '<light pos="0 0 2" dir="0 0 -1" directional="true" diffuse="0.4 0.4 0.4"/>'
        f'<geom name="floor" type="plane" size="{_v(half, half, 0.1)}" '
        f'pos="{_v((x0 + x1) / 2, (y0 + y1) / 2, 0)}" material="grid" contype="0" '
        f'conaffinity="0" friction="{_v(params.mu_g, 0, 0)}"/>'
        f'<site name="goal" type="box" size="{_v(a, a, 0.0005)}" pos="0 0 0.0005" '
        'rgba="0.2 0.8 0.2 0.35"/>'
        + "".join(bodies)
        + "</worldbody><contact>"
        + "".join(pairs)
        + "</contact><actuator>"
        + "".join(acts)
        + "</actuator></mujoco>"
    )
