"""The task contract: what a system folder exports so that everything above ``systems/`` can
train, evaluate and draw it without naming it.

A task is one frozen :class:`Task` object, registered by its system module with
:func:`ttdp.systems.registry.register`. It holds the task's one registry of presets (each
preset: everything a run depends on: model parameters, grid sizes, discount, solver
configuration), builds the DP :class:`~ttdp.dp.Problem` of a preset, draws seeded initial
states, and says which closed-loop episodes succeed. Optional hooks replace the generic
closed-loop evaluation (:func:`ttdp.systems.rollout.evaluate`) by a task's own protocol, and
give the projection as data for the lean runtime.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import torch

from ..dp.config import SolverConfig
from ..dp.problem import Problem

__all__ = ["Task", "TaskPreset", "Evaluation", "EvaluateFn", "SimulateFn", "InitError",
           "preset_field"]


class TaskPreset(Protocol):
    """What generic code reads from a task's preset (a frozen dataclass).

    Attributes:
        params: the task's frozen model parameters (``dt`` [s] among them).
        gamma: per-step discount.
        solver: solver configuration of a run.
    """

    params: Any
    gamma: float
    solver: SolverConfig


@dataclass(frozen=True)
class Evaluation:
    """Closed-loop result of a policy from seeded starts.

    Attributes:
        episodes: number of episodes.
        success_rate: fraction that succeeded, in [0, 1].
        strict_success_rate: fraction under the task's strict criterion (the success rate if
            the task has none).
        left_domain_rate: fraction of episodes that left the task's domain.
        metrics: everything the task reports (``ttdp evaluate --json`` prints it), including
            the three rates above.
        lines: a human-readable summary, one line per entry (``ttdp evaluate`` prints it).
    """

    episodes: int
    success_rate: float
    strict_success_rate: float
    left_domain_rate: float
    metrics: dict[str, float] = field(default_factory=dict)
    lines: tuple[str, ...] = ()


class EvaluateFn(Protocol):
    """A task's closed-loop evaluation protocol.

    Args:
        policy: ``(N, d_s) -> (N, d_a)`` feedback law.
        preset: the training preset (model and discount).
        episodes: number of starts (seeded). which: initial-state set.
        seed: generator seed; ``None``: the set's fixed seed.
        options: task-specific options (e.g. ``sim="mujoco"`` for the pusher).
    """

    def __call__(self, policy: Callable[[torch.Tensor], torch.Tensor], preset: Any, *,
                 episodes: int, which: str, seed: int | None,
                 **options: Any) -> Evaluation: ...


class InitError(ValueError):
    """A start given to a task's ``simulate`` that the task cannot use (wrong length, not
    finite, outside the domain); the message names the argument ``init``."""


class SimulateFn(Protocol):
    """A task's single-episode simulation (``ttdp simulate``).

    Args:
        policy: ``(N, d_s) -> (N, d_a)``. preset: the training preset.
        init: the start, in the task's own short form (the pusher: block pose x, y, theta).
        seconds: episode length [s]. gif, png: files to draw (``None``: none).
        options: task-specific switches (the pusher: ``weight``, ``disturb``).

    Returns:
        A JSON-able dict of the episode's outcome, with ``"summary"``: one line for people,
        and ``"png"`` / ``"gif"`` for the files written.

    Raises:
        InitError: ``init`` is unusable.
    """

    def __call__(self, policy: Callable[[torch.Tensor], torch.Tensor], preset: Any,
                 init: tuple[float, ...], *, seconds: float, gif: str | None,
                 png: str | None, **options: Any) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Task:
    """One registered control task.

    Attributes:
        name: the name the CLI and ``run.json`` use (e.g. ``"pendulum"``).
        presets: the task's presets by name (its one registry).
        default_preset: the preset ``ttdp train NAME`` uses without ``--preset``.
        make_problem: preset -> :class:`~ttdp.dp.Problem`.
        initial_states: ``(preset, which, n, seed) -> (n, d_s)`` float64 starts; ``seed`` None
            means the set's fixed seed.
        success: ``(trajectory (T + 1, N, d_s), params) -> (N,)`` bool.
        horizon: preset -> episode length [s] of an evaluation.
        initial_sets: names accepted by ``initial_states`` (the first is the default).
        evaluate: the task's own evaluation protocol (default: the generic rollout of
            :func:`ttdp.systems.rollout.evaluate`).
        simulate: the task's own single episode, drawn (default: the generic one of
            :func:`ttdp.systems.rollout.simulate`: the whole state as ``init``, a PNG of the
            states over time, no GIF).
        runtime_projection: preset -> the DP projection as data for :mod:`ttdp.runtime`
            (``None``: the runtime is not offered for this task).
        description: one line for listings.
    """

    name: str
    presets: Mapping[str, Any]
    default_preset: str
    make_problem: Callable[[Any], Problem]
    initial_states: Callable[[Any, str, int, int | None], torch.Tensor]
    success: Callable[[torch.Tensor, Any], torch.Tensor]
    horizon: Callable[[Any], float]
    initial_sets: tuple[str, ...] = ("full",)
    evaluate: EvaluateFn | None = None
    simulate: SimulateFn | None = None
    runtime_projection: Callable[[Any], list[dict]] | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"argument 'name': expected a name like 'point_mass', got "
                             f"{self.name!r}")
        if self.default_preset not in self.presets:
            raise ValueError(f"argument 'default_preset': {self.default_preset!r} is not one of "
                             f"the presets {sorted(self.presets)}")
        for key, pr in self.presets.items():
            missing = [f for f in ("params", "gamma", "solver") if not hasattr(pr, f)]
            if missing or not dataclasses.is_dataclass(pr):
                raise TypeError(f"argument 'presets': preset {key!r} must be a dataclass with "
                                f"params, gamma and solver (missing {missing})")
        if not self.initial_sets:
            raise ValueError("argument 'initial_sets': expected at least one set name")

    def preset(self, name: str | None = None) -> Any:
        """The preset ``name`` (default: :attr:`default_preset`).

        Raises:
            ValueError: unknown name (the message lists the presets).
        """
        key = self.default_preset if name is None else name
        if key not in self.presets:
            raise ValueError(f"argument 'preset': task {self.name!r} has presets "
                             f"{sorted(self.presets)}, got {key!r}")
        return self.presets[key]


def preset_field(preset: Any, name: str, default: Any) -> Any:
    """``preset.name`` if the preset has that field, else ``default`` (optional run settings
    such as ``eval_every`` that not every task's preset carries)."""
    return getattr(preset, name, default)
