"""Solution: the value and advantage TTs a solve returns, with problem identity, config,
history and stop reason; saved as one file."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import torch

from .._io import PathLike
from .._validate import check_tensor
from ..tt.evaluate import eval_points
from ..tt.grid import Grid
from ..tt.ops import full
from ..tt.tensor import TT
from .checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from .config import SolverConfig
from .history import IterationRecord, SolveStop, save_history

__all__ = ["Solution"]



@dataclass
class Solution:
    """Result of :func:`ttdp.dp.solve`.

    Attributes:
        V: value TT on the state grid in TT order (``V.grid`` is that grid).
        A: advantage TT on the state grid then the action grid, both in TT order.
        problem: :meth:`Problem.identity` (grids, name, params repr, gamma, dt, TT order).
        fingerprint: the problem's fingerprint.
        config: the :class:`SolverConfig` of the run.
        history: one :class:`IterationRecord` per iteration.
        stop_reason: :class:`SolveStop`.
        iterations: iterations completed.
        rng_state: the run's generator state at the end (lets a run be continued).
    """

    V: TT
    A: TT
    problem: dict
    fingerprint: str
    config: SolverConfig
    history: list[IterationRecord] = field(default_factory=list)
    stop_reason: SolveStop = SolveStop.MAX_ITERATIONS
    iterations: int = 0
    rng_state: torch.Tensor | None = None

    # ----- problem layout -----------------------------------------------------------------
    @property
    def state_grid(self) -> Grid:
        """State grid in natural order."""
        return Grid.from_dict(self.problem["state_grid"])

    @property
    def action_grid(self) -> Grid:
        """Action grid in natural order."""
        return Grid.from_dict(self.problem["action_grid"])

    @property
    def state_order(self) -> tuple[int, ...]:
        return tuple(self.problem["state_order"])

    @property
    def action_order(self) -> tuple[int, ...]:
        return tuple(self.problem["action_order"])

    @property
    def delta(self) -> float:
        """Last relative change of V (``inf`` before any iteration)."""
        return self.history[-1].delta if self.history else float("inf")

    # ----- values -------------------------------------------------------------------------
    def values_on_grid(self) -> torch.Tensor:
        """``V`` at every state node as a dense tensor in natural axis order,
        shape ``state_grid.shape`` (only for grids that fit in memory)."""
        dense = full(self.V)
        return dense.permute(*_inverse(self.state_order))

    def value(self, states: torch.Tensor) -> torch.Tensor:
        """``V`` interpolated at states.

        Args:
            states: ``(N, n)`` float, natural order; discrete coordinates must be choices of
                the state grid (else ``ValueError``), continuous ones are clamped to it.

        Returns:
            ``(N,)``, dtype and device of ``V``.
        """
        check_tensor("states", states, (None, len(self.state_order)), floating=True)
        self.state_grid.check_discrete("states", states)
        x = states[:, list(self.state_order)].to(device=self.V.device, dtype=self.V.dtype)
        return eval_points(self.V, x, out_of_range="clamp", max_batch=self.config.max_batch)

    # ----- files --------------------------------------------------------------------------
    def to_checkpoint(self) -> Checkpoint:
        """The solution as a checkpoint record (``kind="solution"``)."""
        return Checkpoint(
            iteration=self.iterations, V=self.V, A=self.A, config=self.config.to_dict(),
            problem=self.problem, fingerprint=self.fingerprint, history=list(self.history),
            rng_state=self.rng_state, stop_reason=self.stop_reason, kind="solution",
        )

    def save(self, path: PathLike, *, history: PathLike | None = None) -> None:
        """Write the solution to one file atomically (history embedded).

        Args:
            path: target file (``torch.save`` format, loads with ``weights_only=True``).
            history: optionally also write the history as ``.json`` or ``.csv`` there.
        """
        save_checkpoint(self.to_checkpoint(), path)
        if history is not None:
            save_history(self.history, history)

    @classmethod
    def load(
        cls,
        path: PathLike,
        *,
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
    ) -> Solution:
        """Read a solution (or a checkpoint, whose stop reason is then ``MAX_ITERATIONS``).

        Raises:
            CheckpointError: unreadable, corrupt or foreign file.
        """
        ck = load_checkpoint(path, device=device, dtype=dtype)
        try:
            cfg = SolverConfig.from_dict(ck.config)
        except (TypeError, ValueError) as e:
            raise CheckpointError(f"checkpoint '{os.fspath(path)}': bad config ({e})") from e
        return cls.from_checkpoint(ck, cfg)

    @classmethod
    def from_checkpoint(cls, ck: Checkpoint, config: SolverConfig) -> Solution:
        """Wrap a loaded checkpoint."""
        return cls(
            V=ck.V, A=ck.A, problem=ck.problem, fingerprint=ck.fingerprint, config=config,
            history=list(ck.history), stop_reason=ck.stop_reason or SolveStop.MAX_ITERATIONS,
            iterations=ck.iteration, rng_state=ck.rng_state,
        )


def _inverse(order: tuple[int, ...]) -> list[int]:
    inv = [0] * len(order)
    for j, i in enumerate(order):
        inv[i] = j
    return inv
