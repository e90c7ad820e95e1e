"""Training and evaluation of one SB3 agent on the pushing task under a time budget
(used by ``benchmarks/bench_rl.py`` and its smoke tests; needs the ``rl`` extra).

The budget is the DP's training time. It is charged on the training process's CPU clock
(``time.process_time``; one torch thread), which equals wall time on an unloaded core and does
not shrink when other jobs share the machine; the wall time is recorded beside it. Periodic
evaluations (for the learning curves) pause the clock.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import torch

from ttdp.runs import evaluate_policy, read_run
from ttdp.sim import initial_states
from ttdp.sim.rl import BoxActions, GridActions, sb3_policy
from ttdp.sim.rl_envs import make_vec_env

__all__ = ["AgentConfig", "CONFIGS", "train_agent", "median_seconds", "summary"]


@dataclass(frozen=True)
class AgentConfig:
    """One RL setting.

    Attributes:
        name: label in the table.
        algo: ``"PPO"``, ``"SAC"`` or ``"QRDQN"``.
        actions: ``"box"`` (:class:`BoxActions`) or ``"grid"`` (:class:`GridActions` over the
            DP run's action grid).
        n_envs: parallel episodes (one batched :class:`ttdp.sim._rl_vec.TorchVecEnv`).
        kwargs: algorithm keyword arguments beyond the library defaults.
        tuned: ``False`` for the library's standard hyperparameters.
        final_episodes: starts per set of the final evaluation (fewer for slow policies).
        curve_episodes: full-domain starts per periodic evaluation.
        n_curve: periodic evaluations over the budget.
    """

    name: str
    algo: str
    actions: str
    n_envs: int
    kwargs: dict[str, Any] = field(default_factory=dict)
    tuned: bool = False
    final_episodes: int = 1000
    curve_episodes: int = 100
    n_curve: int = 8


CONFIGS: dict[str, AgentConfig] = {
    c.name: c
    for c in (
        # the libraries' defaults (PPO on 8 envs, as PPO is usually run)
        AgentConfig("PPO", "PPO", "box", 8),
        AgentConfig("SAC", "SAC", "box", 1),
        # QR-DQN's default head (200 quantiles x every grid action) costs ~1 s per 1,000
        # states on one thread, so its evaluations use fewer starts
        AgentConfig("QR-DQN", "QRDQN", "grid", 1, final_episodes=20, curve_episodes=10,
                    n_curve=2),
        # one tuned setting each: many batched envs for throughput, larger batches
        AgentConfig(
            "PPO tuned", "PPO", "box", 64, tuned=True,
            kwargs=dict(n_steps=256, batch_size=2048, n_epochs=5, learning_rate=3e-4,
                        gae_lambda=0.95, policy_kwargs=dict(net_arch=[128, 128],
                                                            log_std_init=-0.5)),
        ),
        AgentConfig(
            "SAC tuned", "SAC", "box", 32, tuned=True,
            kwargs=dict(learning_starts=5000, batch_size=512, train_freq=1, gradient_steps=4,
                        learning_rate=1e-3, policy_kwargs=dict(net_arch=[128, 128])),
        ),
        AgentConfig(
            "QR-DQN tuned", "QRDQN", "grid", 16, tuned=True,
            final_episodes=100, curve_episodes=20, n_curve=4,
            kwargs=dict(learning_starts=5000, batch_size=128, train_freq=1, gradient_steps=1,
                        learning_rate=3e-4, target_update_interval=2000,
                        exploration_fraction=0.3, exploration_final_eps=0.05,
                        policy_kwargs=dict(n_quantiles=10, net_arch=[128, 128])),
        ),
    )
}  # fmt: skip


def _algo_class(name: str):
    if name == "QRDQN":
        from sb3_contrib import QRDQN

        return QRDQN
    import stable_baselines3 as sb3

    return getattr(sb3, name)


def median_seconds(f, repeats: int) -> float:
    """Median wall time [s] of ``f()`` over ``repeats`` calls (after one warm-up call)."""
    f()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[len(ts) // 2]


def summary(res, dt: float) -> dict[str, float | None]:
    """Table fields of a :class:`~ttdp.sim.RolloutResult` (returns of ``dt R``, as trained)."""
    m = res.metrics
    return {
        "n": m.n,
        "success": m.success_rate,
        "strict": m.strict_success_rate,
        "left_domain": m.left_domain_rate,
        "entry_time_median": m.entry_time_median if m.entry_time_median == m.entry_time_median
        else None,
        "return_mean": float(res.returns.mean()) * dt,
        "position_error_median": m.position_error_median,
        "theta_error_median": m.theta_error_median,
    }


def train_agent(
    config: AgentConfig,
    seed: int,
    dp_run: str,
    budget_s: float,
    *,
    n_curve: int | None = None,
    curve_episodes: int | None = None,
    final_episodes: int | None = None,
    save: str | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Train ``config`` with ``seed`` for ``budget_s`` CPU seconds, then evaluate it.

    Args:
        config: the RL setting.
        seed: seed of the agent and of its envs.
        dp_run: a DP run directory (its preset gives the model, dt and the action grid).
        budget_s: training budget [CPU s of this process].
        n_curve: periodic evaluations over the budget (default: the config's).
        curve_episodes: full-domain starts per periodic evaluation (default: the config's).
        final_episodes: starts per set (central, full) of the final evaluation; 0 skips it
            (default: the config's).
        save: write the model here (``.zip``) if given.
        max_steps: also stop after this many env steps (smoke tests).

    Returns:
        JSON-able dict: config, seed, budget, steps, CPU and wall seconds, machine load,
        ``curve`` (list of ``{cpu_s, wall_s, steps, success, strict}``), final ``central`` /
        ``full`` summaries and the policy latency [ms] for 1 and 1,000 states.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    n_curve = config.n_curve if n_curve is None else n_curve
    curve_episodes = config.curve_episodes if curve_episodes is None else curve_episodes
    final_episodes = config.final_episodes if final_episodes is None else final_episodes
    preset = read_run(dp_run).preset
    params = preset.params
    codec = BoxActions(params) if config.actions == "box" else GridActions(preset.grids.action)
    env = make_vec_env(codec, config.n_envs, params, seed=seed)
    model = _algo_class(config.algo)("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                                     **config.kwargs)
    policy = sb3_policy(model, codec, params)
    curve: list[dict[str, float]] = []
    loads: list[float] = []

    class Budget(BaseCallback):
        """Stop at the budget; evaluate every budget / n_curve (clock paused meanwhile)."""

        def __init__(self) -> None:
            super().__init__()
            self.paused = 0.0
            self.paused_wall = 0.0
            self.next_eval = 0.0

        def used(self) -> float:
            return time.process_time() - self.c0 - self.paused

        def _on_training_start(self) -> None:
            self.c0, self.w0 = time.process_time(), time.perf_counter()
            self.evaluate(0.0)
            self.next_eval = budget_s / n_curve

        def evaluate(self, used: float) -> None:
            c, w = time.process_time(), time.perf_counter()
            res = evaluate_policy(policy, preset, episodes=curve_episodes, which="full")
            curve.append({"cpu_s": used, "wall_s": w - self.w0 - self.paused_wall,
                          "steps": int(self.model.num_timesteps),
                          "success": res.metrics.success_rate,
                          "strict": res.metrics.strict_success_rate})
            loads.append(os.getloadavg()[0])
            self.paused += time.process_time() - c
            self.paused_wall += time.perf_counter() - w

        def _on_step(self) -> bool:
            used = self.used()
            # schedules (learning rate, exploration) run over the budget, not a step count:
            # SB3 reads progress as num_timesteps / _total_timesteps
            frac = min(max(used / budget_s, 1e-6), 1.0)
            self.model._total_timesteps = max(int(self.model.num_timesteps / frac), 1)
            if used >= self.next_eval and used < budget_s:
                self.evaluate(used)
                self.next_eval += budget_s / n_curve
            if max_steps is not None and self.model.num_timesteps >= max_steps:
                return False
            return used < budget_s

    cb = Budget()
    model.learn(total_timesteps=10**12, callback=cb)
    used, wall = cb.used(), time.perf_counter() - cb.w0 - cb.paused_wall
    cb.evaluate(used)
    out: dict[str, Any] = {
        "config": config.name, "algo": config.algo, "actions": config.actions,
        "n_envs": config.n_envs, "tuned": config.tuned, "seed": seed, "budget_s": budget_s,
        "steps": int(model.num_timesteps), "train_cpu_s": used, "train_wall_s": wall,
        "load_mean": sum(loads) / len(loads), "curve": curve,
        "torch": torch.__version__,
    }  # fmt: skip
    if final_episodes > 0:
        for which in ("central", "full"):
            res = evaluate_policy(policy, preset, episodes=final_episodes, which=which)
            out[which] = summary(res, params.dt)
        x = initial_states("full", 1000, params=params)
        out["latency_1_ms"] = 1e3 * median_seconds(lambda: policy(x[:1]), 100)
        out["latency_1000_ms"] = 1e3 * median_seconds(lambda: policy(x), 5)
    if save:
        model.save(save)
    env.close()
    return out
