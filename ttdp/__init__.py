"""ttdp: dynamic programming with tensor-train value and advantage functions for hybrid control."""

__version__ = "0.1.0"

__all__ = ["__version__"]
