"""TTGO: argmax/argmin over some axes of a TT, conditioned on points of the others."""

from .candidates import top_actions
from .condition import Conditioned, condition
from .errors import TTGOError
from .global_opt import GlobalResult, global_max, global_min
from .ttgo import (
    EXACT,
    GLOBAL,
    POLICY,
    SOLVER,
    ArgmaxResult,
    Prepared,
    TTGOConfig,
    argmax,
    argmin,
    prepare,
)

__all__ = [
    "TTGOConfig",
    "POLICY",
    "SOLVER",
    "EXACT",
    "GLOBAL",
    "ArgmaxResult",
    "Prepared",
    "prepare",
    "argmax",
    "argmin",
    "top_actions",
    "Conditioned",
    "condition",
    "GlobalResult",
    "global_max",
    "global_min",
    "TTGOError",
]
