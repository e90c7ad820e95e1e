"""The one exception type of ttdp.optim."""

from __future__ import annotations

__all__ = ["TTGOError"]


class TTGOError(ValueError):
    """Bad input to a TTGO function; the message names the argument and the expected form."""
