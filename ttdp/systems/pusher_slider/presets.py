"""Named training presets of the pushing task: ``tiny``, ``quick`` and ``paper``.

A preset fixes everything a training run depends on: the grids, the model parameters (and
so the reward), the discount, the solver configuration and the periodic evaluation.
``ttdp train pusher --preset NAME`` maps one-to-one onto :data:`TRAIN_PRESETS`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

from ...dp.config import SolverConfig
from ...dp.problem import Problem, RewardScaling
from ...optim import TTGOConfig
from ...tt.cross import CrossConfig
from .grids import PAPER_GRID, QUICK_GRID, TINY_GRID, PusherSliderGrids
from .params import PAPER, PusherSliderParams
from .task import DISCOUNT, make_problem

__all__ = ["PusherTrainPreset", "TRAIN_PRESETS", "get_train_preset"]


@dataclass(frozen=True)
class PusherTrainPreset:
    """Everything a pushing training run depends on.

    Attributes:
        name: preset name.
        grids: state and action grids.
        params: model parameters (nominal model; reward mode inside).
        gamma: per-step discount.
        solver: solver configuration.
        eval_every: run the periodic closed-loop evaluation every this many iterations.
        eval_episodes: episodes of the periodic evaluation (seeded starts, full domain).
        description: one line for ``--help`` and reports.
        world: the physical block and pusher that other simulators (MuJoCo) build, when they
            differ from the model the policy is trained on (``params``); ``None``: ``params``.
        forward: the transition function of training: ``"model"`` (the quasi-static model,
            what ``ttdp train`` runs) or ``"mujoco"`` (MuJoCo steps, trained by
            ``python -m ttdp.mujoco_train``; ``ttdp train`` refuses it).
    """

    name: str
    grids: PusherSliderGrids
    params: PusherSliderParams
    gamma: float
    solver: SolverConfig
    eval_every: int
    eval_episodes: int
    description: str
    world: PusherSliderParams | None = None
    forward: Literal["model", "mujoco"] = "model"

    def problem(self) -> Problem:
        """The :class:`~ttdp.dp.Problem` of this preset."""
        return make_problem(self.grids, self.params, gamma=self.gamma)

    def with_solver(self, **changes: object) -> PusherTrainPreset:
        """A copy whose solver configuration has some fields changed."""
        return replace(self, solver=self.solver.replace(**changes))


_TTGO = TTGOConfig(k=10)
# Stop once V changes by less than 0.2 % per iteration. The contraction is gamma = 0.99 per
# value update, so 1e-4 would take hundreds of iterations, and it sits below the value cross's
# own resolution (eps 1e-3): a cross whose start is within eps returns it unchanged. Measured
# on `quick` (1,000 starts per set): stopping at delta 5e-3 (iteration 46) left 4 full-domain
# starts idle 3 mm short of contact (99.6 %); at 2.5e-3 (iteration 64) 1 central start stayed
# 3.9 cm off (99.9 %); 80 iterations (delta 2e-3) succeeded from all starts of both sets.
_DELTA_MAX = 2e-3

TRAIN_PRESETS: dict[str, PusherTrainPreset] = {
    "tiny": PusherTrainPreset(
        name="tiny",
        grids=TINY_GRID,
        params=PAPER,
        gamma=DISCOUNT,
        solver=SolverConfig(
            value=CrossConfig(eps=1e-2, max_rank=12, max_sweeps=3),
            advantage=CrossConfig(eps=1e-2, max_rank=16, max_sweeps=3), n_v=1, delta_max=1e-3,
            max_iterations=4, ttgo=_TTGO, reward_scaling=RewardScaling.DT, max_batch=2**15,
        ),
        eval_every=2,
        eval_episodes=20,
        description="smoke test: coarse grid, a few iterations (well under a minute)",
    ),
    "quick": PusherTrainPreset(
        name="quick",
        grids=QUICK_GRID,
        params=PAPER,
        gamma=DISCOUNT,
        solver=SolverConfig(
            value=CrossConfig(eps=1e-3, max_rank=40, max_sweeps=4),
            advantage=CrossConfig(eps=1e-3, max_rank=60, max_sweeps=4), n_v=2, delta_max=_DELTA_MAX,
            max_iterations=100, ttgo=_TTGO, reward_scaling=RewardScaling.DT, max_batch=2**16,
        ),
        eval_every=10,
        eval_episodes=100,
        description="coarse grid that trains on a 2-core CPU in minutes",
    ),
    "paper": PusherTrainPreset(
        name="paper",
        grids=PAPER_GRID,
        params=PAPER,
        gamma=DISCOUNT,
        # Measured on this grid (benchmarks/RESULTS.md, "Pushing: paper preset"): with 5
        # advantage sweeps the warm cross fell behind from iteration 12 (error 2-3x eps) and
        # the cold retry could not catch up; with the one-node-slice test the ~5 validation
        # points per node of the 200-node axes added pivots the functions did not need (V rank
        # 21 -> 46, A at its cap by iteration 19). Both are off here.
        # The value cross's error alternates from node to node on the 200-node s_theta and p_y
        # axes; a step moves a few nodes, so it does not cancel in V(f(s, a)) - V(s) and the
        # advantage cross chased it until its rank hit the cap (iteration 16-18, then 0-49 %
        # success). Two passes of the three-point filter on those axes remove it; one pass
        # only delayed the growth, and filtering s_x, s_y as well did worse (docs/solver.md).
        solver=SolverConfig(
            value=CrossConfig(eps=1e-3, max_rank=100, max_sweeps=5, slice_factor=None),
            advantage=CrossConfig(eps=1e-3, max_rank=150, max_sweeps=8, slice_factor=None),
            n_v=2, delta_max=_DELTA_MAX, max_iterations=80, ttgo=_TTGO,
            reward_scaling=RewardScaling.DT, max_batch=10**5,
            value_smoothing=("s_theta", "s_theta", "p_y", "p_y"), stop_on_inaccurate=2.0,
        ),
        eval_every=5,
        eval_episodes=100,
        description="the paper's setup: 200 nodes per continuous state axis, 50 per action axis",
    ),
}


# Robust training, its cheap form: the quasi-static model with the limit-surface length and
# pusher friction that fit MuJoCo's open-loop pushes best (docs/mujoco_validation.md); the
# grids, discount and solver are those of `quick`.
MUJOCO_FIT = replace(PAPER, c_override=0.0446, mu_p=0.256)
TRAIN_PRESETS["quick_mujoco_fit"] = replace(
    TRAIN_PRESETS["quick"], name="quick_mujoco_fit", params=MUJOCO_FIT, world=PAPER,
    description="quick, trained on the model parameters fitted to MuJoCo (c 44.6 mm, mu_p 0.256)",
)


def get_train_preset(name: str) -> PusherTrainPreset:
    """Training preset by name: ``"tiny"``, ``"quick"`` or ``"paper"``."""
    try:
        return TRAIN_PRESETS[name]
    except KeyError:
        raise ValueError(
            f"argument 'preset': expected one of {sorted(TRAIN_PRESETS)}, got {name!r}"
        ) from None


# MuJoCo as the forward model (ttdp/sim/mujoco_invariant.py): the `quick` grids, discount and
# solver, every backup's next state a MuJoCo step of the nominal world. `ttdp train` builds the
# quasi-static problem of a preset; this one is trained by `python -m ttdp.mujoco_train`.
TRAIN_PRESETS["quick_mujoco_f"] = replace(
    TRAIN_PRESETS["quick"], name="quick_mujoco_f", world=PAPER, forward="mujoco",
    description="quick with MuJoCo as f (train with python -m ttdp.mujoco_train)",
)
