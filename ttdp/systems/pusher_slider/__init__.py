"""Pusher-slider: quasi-static planar pushing with contact modes and face switching.

Model: quasi-static pushing, specified in ``docs/pusher_slider.md`` ("spec section N" in
this package). Pure batched functions plus frozen
parameters: :func:`step`, :func:`mode`, :func:`reward`, :func:`project`, with presets
:data:`PAPER`, :data:`AUTHORS_CODE`, :data:`WEIGHTED` and grids :data:`PAPER_GRID`,
:data:`QUICK_GRID`, :data:`TINY_GRID`.
"""

from .dynamics import (
    Derivatives,
    Mode,
    StepResult,
    check_actions,
    check_states,
    cone_slopes,
    derivatives,
    disturb,
    face_rotation,
    mode,
    project,
    projection_spec,
    pusher_world_position,
    step,
    step_with_mode,
    stick_threshold,
    wrap_angle,
)
from .grids import (
    ACTION_NAMES,
    FACES,
    PAPER_GRID,
    QUICK_GRID,
    STATE_NAMES,
    TINY_GRID,
    PusherSliderGrids,
    make_grids,
)
from .params import (
    AUTHORS_CODE,
    PAPER,
    PRESETS,
    WEIGHTED,
    PusherSliderParams,
    RewardConfig,
    centre_of_pressure,
    get_params,
    limit_surface_c,
    pressure,
    uniform_c,
    with_load,
)
from .protocol import TASK, evaluate_policy
from .reward import is_switch, reward

__all__ = [
    "TASK",
    "evaluate_policy",
    "ACTION_NAMES",
    "AUTHORS_CODE",
    "Derivatives",
    "FACES",
    "Mode",
    "PAPER",
    "PAPER_GRID",
    "PRESETS",
    "PusherSliderGrids",
    "PusherSliderParams",
    "QUICK_GRID",
    "RewardConfig",
    "STATE_NAMES",
    "StepResult",
    "TINY_GRID",
    "WEIGHTED",
    "centre_of_pressure",
    "check_actions",
    "check_states",
    "cone_slopes",
    "derivatives",
    "disturb",
    "face_rotation",
    "get_params",
    "is_switch",
    "limit_surface_c",
    "make_grids",
    "mode",
    "pressure",
    "project",
    "projection_spec",
    "pusher_world_position",
    "reward",
    "step",
    "step_with_mode",
    "stick_threshold",
    "uniform_c",
    "with_load",
    "wrap_angle",
]
