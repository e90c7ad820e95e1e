"""ttdp.viz: pictures of the pushing task (block, pusher, target, trajectories, animations).

matplotlib is imported only when a drawing function runs (install the ``plot`` extra).
"""

from .animate import animate_episode, ffmpeg_available
from .draw import (
    atomic_output,
    block_outline,
    draw_block,
    draw_pusher,
    draw_scene,
    draw_target,
    new_figure,
    pusher_position,
    render_rgb,
    save_figure,
    setup_axes,
)
from .trajectories import episodes_from_tensor, plot_rollout, plot_trajectories

__all__ = [
    "animate_episode",
    "atomic_output",
    "block_outline",
    "draw_block",
    "draw_pusher",
    "draw_scene",
    "draw_target",
    "episodes_from_tensor",
    "ffmpeg_available",
    "new_figure",
    "plot_rollout",
    "plot_trajectories",
    "pusher_position",
    "render_rgb",
    "save_figure",
    "setup_axes",
]
