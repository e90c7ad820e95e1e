"""ttdp.systems: pure batched dynamics and rewards with frozen parameters and named presets."""

from . import cartpole, hybrid_toy, pendulum, point_mass, pusher_slider

__all__ = ["cartpole", "hybrid_toy", "pendulum", "point_mass", "pusher_slider"]
