"""MuJoCo as the transition function ``f(s, a)`` of the DP (``mujoco`` extra).

:class:`MujocoStep` is a picklable ``step(states (N, 6), actions (N, 3)) -> (N, 6)``: each state
is set up in MuJoCo with the block at rest and the pusher still (touching when ``p_x = x_touch``),
advanced by one control step, and read back. Each process builds its simulator once and keeps
it, so the object can be sent to executor workers (:mod:`ttdp.dp.executors`) as it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..systems.pusher_slider.params import PusherSliderParams
from .mujoco_model import DEFAULT_CONFIG, MujocoConfig

__all__ = ["MujocoStep", "make_mujoco_problem"]

_SIMS: dict = {}  # (params, config) -> MujocoSimulator, one per process


@dataclass(frozen=True)
class MujocoStep:
    """One MuJoCo control step from quasi-static states.

    Attributes:
        params: geometry, friction, load and ``dt``.
        config: MuJoCo modelling choices.
    """

    params: PusherSliderParams
    config: MujocoConfig = DEFAULT_CONFIG

    def simulator(self):
        """This process's :class:`~ttdp.sim.mujoco.MujocoSimulator` for these settings."""
        key = (self.params, self.config)
        sim = _SIMS.get(key)
        if sim is None:
            from .mujoco import MujocoSimulator

            sim = _SIMS[key] = MujocoSimulator(self.params, self.config)
        return sim

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(N, 6), (N, 3) -> (N, 6)`` next states (dtype/device of ``states``)."""
        if states.shape[0] == 0:
            return states.clone()
        sim = self.simulator()
        x = sim.reset(states)
        nxt, _ = sim.step(torch.arange(states.shape[0]), x, actions)
        return nxt.to(states.dtype)


def make_mujoco_problem(grids, params: PusherSliderParams, executor=None, *,
                        config: MujocoConfig = DEFAULT_CONFIG, chunk_size: int | None = None,
                        gamma: float | None = None):  # fmt: skip
    """The pushing :class:`~ttdp.dp.Problem` with MuJoCo as ``step``, run through ``executor``.

    Args:
        grids: :class:`~ttdp.systems.pusher_slider.PusherSliderGrids`.
        params: model parameters (reward, projection, and the MuJoCo model's geometry).
        executor: a :mod:`ttdp.dp.executors` executor (default in-process).
        config: MuJoCo modelling choices.
        chunk_size: points per chunk (default: each batch split evenly over the workers).
        gamma: discount (default the task's).

    Returns:
        ``(problem, step)``: the problem and its :class:`~ttdp.dp.executors.DistributedStep`
        (whose ``stats`` count points, chunks and retries).
    """
    from dataclasses import replace

    from ..dp.executors import DistributedStep
    from ..systems.pusher_slider.task import DISCOUNT, make_problem

    step = DistributedStep(MujocoStep(params, config), executor, chunk_size=chunk_size)
    base = make_problem(grids, params, gamma=DISCOUNT if gamma is None else gamma)
    return replace(base, name="pusher_slider_mujoco", step=step), step
