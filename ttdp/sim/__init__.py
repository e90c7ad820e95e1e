"""ttdp.sim."""
