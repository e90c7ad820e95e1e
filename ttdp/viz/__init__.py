"""ttdp.viz."""
