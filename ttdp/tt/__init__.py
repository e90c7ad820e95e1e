"""TT core: grids, tensor trains, evaluation, arithmetic, rounding and TT-Cross.

Imports only torch; knows nothing of control.
"""

from .create import const, from_dense, ones, rand, zeros
from .cross import CrossConfig, CrossInfo, CrossResult, StopReason, cross
from .evaluate import DEFAULT_MAX_BATCH, eval_indices, eval_points, point_slices
from .grid import Axis, Grid, OutOfRange
from .io import TTFileError, from_state, load, load_metadata, save, to_state
from .maxvol import maxvol, rect_maxvol
from .ops import add, dot, full, hadamard, mean, norm, scale, sum
from .round import orthogonalize, round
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
    "zeros",
    "ones",
    "const",
    "rand",
    "from_dense",
    "add",
    "scale",
    "hadamard",
    "dot",
    "norm",
    "sum",
    "mean",
    "full",
    "orthogonalize",
    "round",
    "save",
    "load",
    "load_metadata",
    "to_state",
    "from_state",
    "TTFileError",
    "cross",
    "CrossConfig",
    "CrossInfo",
    "CrossResult",
    "StopReason",
    "maxvol",
    "rect_maxvol",
]
