"""ttdp.optim."""
