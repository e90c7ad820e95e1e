"""ttdp.dp: control problems, the TT value-iteration solver (Algorithm 1), policies,
checkpoints, and dense value iteration as the reference for small problems."""

from .checkpoint import (
    Checkpoint,
    CheckpointError,
    ProblemMismatch,
    check_compatible,
    load_checkpoint,
    save_checkpoint,
)
from .config import RESUME_FREE_FIELDS, SOLVER_PRESETS, ConfigMismatch, SolverConfig
from .dense import (
    DenseConfig,
    DensePolicy,
    DenseSolution,
    DenseTooLarge,
    dense_value_iteration,
    interpolate_dense,
    interpolation_corners,
    table_bytes,
)
from .history import (
    PHASES,
    IterationRecord,
    SolveStop,
    history_to_csv,
    history_to_json,
    load_history,
    save_history,
)
from .policy import Policy
from .problem import NonFiniteError, Problem, ProblemError, RewardScaling
from .solution import Solution
from .solver import Callback, CrossAccuracyWarning, solve

__all__ = [
    "Problem",
    "ProblemError",
    "NonFiniteError",
    "RewardScaling",
    "SolverConfig",
    "SOLVER_PRESETS",
    "RESUME_FREE_FIELDS",
    "ConfigMismatch",
    "solve",
    "Callback",
    "CrossAccuracyWarning",
    "Solution",
    "Policy",
    "IterationRecord",
    "SolveStop",
    "PHASES",
    "history_to_json",
    "history_to_csv",
    "save_history",
    "load_history",
    "Checkpoint",
    "CheckpointError",
    "ProblemMismatch",
    "save_checkpoint",
    "load_checkpoint",
    "check_compatible",
    "DenseConfig",
    "DenseSolution",
    "DenseTooLarge",
    "DensePolicy",
    "dense_value_iteration",
    "interpolation_corners",
    "interpolate_dense",
    "table_bytes",
]
