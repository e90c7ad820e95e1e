"""ttdp.sim: batched rollouts, evaluation metrics, initial-state sets, disturbance scenario,
baseline policy and the Gymnasium env (registered as ``ttdp/PusherSlider-v0`` on import when
gymnasium is installed)."""

from ..systems.pusher_slider.initial_states import (
    INITIAL_SET_SEEDS,
    SET_SIZE,
    initial_states,
    paper_initial_state,
    sample_initial_states,
)
from ..systems.pusher_slider.metrics import (
    AUTHORS_SUCCESS,
    PRIMARY,
    STRICT,
    EpisodeMetrics,
    FinalErrors,
    SuccessCriterion,
    final_errors,
    in_domain,
    in_tolerance,
    summarize,
)
from ..systems.pusher_slider.rollout import (
    PAPER_DISTURBANCE,
    DisturbanceScenario,
    Policy,
    RolloutResult,
    episode_steps,
    rollout,
)
from .baselines import CentrePushBaseline, FeedbackPushBaseline

__all__ = [
    "AUTHORS_SUCCESS",
    "CentrePushBaseline",
    "DisturbanceScenario",
    "EpisodeMetrics",
    "FeedbackPushBaseline",
    "FinalErrors",
    "INITIAL_SET_SEEDS",
    "PAPER_DISTURBANCE",
    "PRIMARY",
    "Policy",
    "RolloutResult",
    "SET_SIZE",
    "STRICT",
    "SuccessCriterion",
    "episode_steps",
    "final_errors",
    "in_domain",
    "in_tolerance",
    "initial_states",
    "paper_initial_state",
    "rollout",
    "sample_initial_states",
    "summarize",
]

try:  # gymnasium is an optional extra; the env registers itself on import
    from .env import ENV_ID, PusherSliderEnv, register_envs
except ModuleNotFoundError as exc:  # pragma: no cover - only without the 'gym' extra
    if exc.name != "gymnasium":
        raise
else:
    __all__ += ["ENV_ID", "PusherSliderEnv", "register_envs"]
