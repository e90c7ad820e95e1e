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
from .states import plot_states
from .success_map import OUTCOME_COLOURS, binned_rate, edge_distance, plot_success_maps
from .trajectories import episodes_from_tensor, plot_rollout, plot_trajectories

__all__ = [
    "plot_states",
    "OUTCOME_COLOURS",
    "animate_episode",
    "atomic_output",
    "binned_rate",
    "block_outline",
    "draw_block",
    "draw_pusher",
    "draw_scene",
    "draw_target",
    "edge_distance",
    "episodes_from_tensor",
    "ffmpeg_available",
    "new_figure",
    "plot_rollout",
    "plot_success_maps",
    "plot_trajectories",
    "pusher_position",
    "render_rgb",
    "save_figure",
    "setup_axes",
]
