"""TT core: grids, tensor trains, evaluation, arithmetic, rounding and TT-Cross.

Imports only torch; knows nothing of control.
"""

from .evaluate import DEFAULT_MAX_BATCH, eval_indices, eval_points, point_slices
from .grid import Axis, Grid, OutOfRange
from .tensor import TT

__all__ = [
    "Axis",
    "Grid",
    "OutOfRange",
    "TT",
    "DEFAULT_MAX_BATCH",
    "eval_indices",
    "eval_points",
    "point_slices",
]
