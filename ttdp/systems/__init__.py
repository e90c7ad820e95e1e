"""ttdp.systems: the registered control tasks (pure batched dynamics and rewards, frozen
parameters, named presets) and the task contract everything above this package uses.

Each system module registers one :class:`Task`; :func:`get_task` finds it by name.
"""

from . import cartpole, hybrid_toy, pendulum, point_mass, pusher_slider
from .angles import wrap_angle
from .registry import get_task, register, task_names
from .task import Evaluation, Task

__all__ = [
    "Evaluation",
    "Task",
    "cartpole",
    "get_task",
    "hybrid_toy",
    "pendulum",
    "point_mass",
    "pusher_slider",
    "register",
    "task_names",
    "wrap_angle",
]
