"""ttdp.systems."""
