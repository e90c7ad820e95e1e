"""Pictures of pusher-slider trajectories from MuJoCo's own renderer (``mujoco`` extra).

Rendering is headless: MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it is first
imported, and :func:`ttdp.sim.mujoco.require_mujoco` sets it to ``egl`` when unset (``osmesa``
is the software alternative where EGL is missing). When no GL context can be made,
:func:`render_episode` raises :class:`RenderUnavailable`, and callers may fall back to the
matplotlib drawing of :mod:`ttdp.viz`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import torch

from ..systems.pusher_slider.params import PusherSliderParams
from .mujoco_model import DEFAULT_CONFIG, MujocoConfig

__all__ = ["RenderUnavailable", "render_frames", "render_episode"]


class RenderUnavailable(RuntimeError):
    """No headless OpenGL context (EGL or OSMesa) could be created."""


def _renderer(params: PusherSliderParams, config: MujocoConfig, size: int):
    from .mujoco import MujocoSimulator, require_mujoco

    mujoco = require_mujoco()
    sim = MujocoSimulator(params, config)

    try:
        r = mujoco.Renderer(sim.model, size, size)
    except Exception as exc:  # the GL backends raise several unrelated types
        raise RenderUnavailable(
            f"MuJoCo could not create a headless GL context with MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL')!r} ({type(exc).__name__}: {exc})"
        ) from exc
    cam = mujoco.MjvCamera()
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    cam.lookat[:] = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    cam.distance = 1.35 * max(x1 - x0, y1 - y0) + 0.2
    cam.elevation, cam.azimuth = -90.0, 90.0
    return sim, r, cam, mujoco


def _add_marker(scene, mujoco, pos, size, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom], int(mujoco.mjtGeom.mjGEOM_SPHERE), np.array([size, 0, 0]),
        np.asarray(pos, dtype=np.float64), np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32),
    )  # fmt: skip
    scene.ngeom += 1


def render_frames(
    states: torch.Tensor,
    params: PusherSliderParams,
    *,
    indices: list[int] | None = None,
    config: MujocoConfig = DEFAULT_CONFIG,
    size: int = 320,
    trail: bool = True,
) -> list[np.ndarray]:
    """Top-down frames of a trajectory, posed in the MuJoCo model and drawn by MuJoCo.

    Args:
        states: ``(T, 6)`` float ``[m, m, rad, m, m, face]`` (e.g. a recorded trajectory).
        params: model parameters (geometry, load).
        indices: which states to draw (default all).
        config: modelling choices of the model drawn.
        size: frame width and height [pixels].
        trail: mark the block centres of the states up to each frame.

    Returns:
        uint8 arrays ``(size, size, 3)``, one per index.
    """
    x = torch.as_tensor(states, dtype=torch.float64).reshape(-1, 6)
    idx = list(range(x.shape[0])) if indices is None else list(indices)
    sim, r, cam, mujoco = _renderer(params, config, size)
    d = mujoco.MjData(sim.model)
    frames = []
    try:
        for t in idx:
            sim.reset(x[t : t + 1])
            mujoco.mj_setState(sim.model, d, sim.physics[0], sim._spec)
            mujoco.mj_forward(sim.model, d)
            r.update_scene(d, camera=cam)
            if trail:
                for k in range(0, t + 1, max(1, t // 150)):
                    _add_marker(r.scene, mujoco, (x[k, 0], x[k, 1], 0.002), 0.004,
                                (0.85, 0.2, 0.2, 0.8))  # fmt: skip
            pw = sim.physics[0, sim._qp : sim._qp + 2]  # the 5 mm pusher, drawn larger
            _add_marker(r.scene, mujoco, (pw[0], pw[1], 0.03), 0.008, (0.15, 0.3, 0.95, 1.0))
            frames.append(r.render().copy())
    finally:
        r.close()
    return frames


def _write_png(path: Path, img: np.ndarray) -> None:
    from PIL import Image

    from ..viz.draw import atomic_output

    atomic_output(path, lambda tmp: Image.fromarray(img).save(tmp))


def _write_gif(path: Path, frames: list[np.ndarray], fps: float) -> None:
    from PIL import Image

    from ..viz.draw import atomic_output

    ims = [Image.fromarray(f) for f in frames]
    dur = int(round(1000.0 / fps))

    def write(tmp: str) -> None:
        ims[0].save(tmp, save_all=True, append_images=ims[1:], duration=dur, loop=0)

    atomic_output(path, write)


def render_episode(
    states: torch.Tensor,
    params: PusherSliderParams,
    *,
    png: str | os.PathLike | None = None,
    gif: str | os.PathLike | None = None,
    config: MujocoConfig = DEFAULT_CONFIG,
    max_frames: int = 150,
    size: int = 320,
) -> dict[str, str]:
    """Write an episode as a PNG (last frame with the block-centre trail) and/or a GIF.

    Args:
        states: ``(T + 1, 6)`` float trajectory ``[m, m, rad, m, m, face]``.
        params: model parameters.
        png: path of the picture; gif: path of the animation (about 10 s long at most).
        config: modelling choices; max_frames: frames of the GIF; size: pixels per side.

    Returns:
        ``{"png": path, "gif": path}`` for the files written.

    Raises:
        RenderUnavailable: no headless GL context.
    """
    x = torch.as_tensor(states, dtype=torch.float64).reshape(-1, 6)
    out: dict[str, str] = {}
    if png is not None:
        (img,) = render_frames(x, params, indices=[x.shape[0] - 1], config=config, size=size)
        _write_png(Path(png), img)
        out["png"] = str(png)
    if gif is not None:
        every = max(1, math.ceil(x.shape[0] / max_frames))
        idx = list(range(0, x.shape[0], every))
        if idx[-1] != x.shape[0] - 1:
            idx.append(x.shape[0] - 1)
        frames = render_frames(x, params, indices=idx, config=config, size=size)
        _write_gif(Path(gif), frames, fps=min(15.0, len(frames) / 5.0 + 1.0))
        out["gif"] = str(gif)
    return out
