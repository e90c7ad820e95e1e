"""ttdp.dp."""
