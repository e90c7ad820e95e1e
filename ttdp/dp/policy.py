"""Policy: the feedback law ``pi(s) = argmax_a A(s, a)`` of a solution, by TTGO on the
advantage TT (states interpolated between grid nodes, actions on the action grid), optionally
restricted to admissible actions (those whose step stays in the domain)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from .._io import PathLike
from .._validate import check_int, check_tensor
from ..optim import Prepared, argmax, prepare
from ..tt.evaluate import point_slices
from ..tt.tensor import TT
from .constraint import enforce
from .problem import ProjectFn
from .solution import Solution

__all__ = ["Policy"]


AdmissibleFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class Policy:
    """A loaded TT policy.

    Args:
        solution: a :class:`Solution` (or use :meth:`load`).
        ttgo: TTGO settings for the argmax (default: the solution's ``config.ttgo``).
        project: optional ``project(states (N, n)) -> (N, n)`` (natural order) applied before
            the lookup; without it, states outside the grid are clamped and angles wrapped by
            the interpolation itself.
        admissible: optional ``admissible(states (N, n), actions (N, m)) -> (N,) bool`` (natural
            order, unprojected states), e.g. :meth:`Problem.admissible` (the step stays in the
            domain). Where TTGO's action is not admissible, the action is the best admissible
            node of the action grid by exact enumeration of ``A`` (the TTGO action stays if no
            node is admissible). Only those states pay for it.
        max_batch: most states searched at once, and most (state, action) pairs of one
            enumeration (memory bound of :meth:`act` and :meth:`advantage`; default the
            solution's ``config.max_batch``).

    States whose discrete coordinates (e.g. the pusher's face) are not choices of the state grid
    are rejected with ``ValueError``; continuous coordinates outside the grid are clamped.
    """

    def __init__(
        self,
        solution: Solution,
        *,
        ttgo: Any = None,
        project: ProjectFn | None = None,
        admissible: AdmissibleFn | None = None,
        max_batch: int | None = None,
    ) -> None:
        if not isinstance(solution, Solution):
            got = type(solution).__name__
            raise TypeError(f"argument 'solution': expected a Solution, got {got}")
        self.solution = solution
        self.ttgo = ttgo if ttgo is not None else solution.config.ttgo
        self.project = project
        if admissible is not None and not callable(admissible):
            raise TypeError("argument 'admissible': expected a callable or None")
        self.admissible = admissible
        mb = solution.config.max_batch if max_batch is None else max_batch
        self.max_batch = check_int("max_batch", mb, minimum=1)
        self.state_order = list(solution.state_order)
        self._state_grid = solution.state_grid
        self._action_grid = solution.action_grid
        inv = [0] * len(solution.action_order)
        for j, i in enumerate(solution.action_order):
            inv[i] = j
        self._action_inv = inv
        self._copies: dict[tuple[str, torch.dtype], TT] = {}
        self._prepared: dict[tuple[str, torch.dtype], Prepared] = {}
        self._all_actions: dict[tuple[str, torch.dtype], tuple[torch.Tensor, torch.Tensor]] = {}

    @classmethod
    def load(
        cls,
        path: PathLike,
        *,
        ttgo: Any = None,
        project: ProjectFn | None = None,
        admissible: AdmissibleFn | None = None,
    ) -> Policy:
        """A policy from a solution (or checkpoint) file; see :meth:`Solution.load`."""
        return cls(Solution.load(path), ttgo=ttgo, project=project, admissible=admissible)

    @property
    def n_state(self) -> int:
        return len(self.state_order)

    @property
    def n_action(self) -> int:
        return len(self._action_inv)

    def _advantage(self, device: torch.device, dtype: torch.dtype) -> TT:
        key = (str(device), dtype)
        a = self._copies.get(key)
        if a is None:
            a = self.solution.A.to(device=device, dtype=dtype)
            self._copies[key] = a
        return a

    def _prepare(self, device: torch.device, dtype: torch.dtype) -> Prepared:
        key = (str(device), dtype)
        p = self._prepared.get(key)
        if p is None:
            p = prepare(self._advantage(device, dtype), self.n_state, self.ttgo)
            self._prepared[key] = p
        return p

    def act(self, states: torch.Tensor) -> torch.Tensor:
        """Actions for states.

        Args:
            states: ``(N, n)`` or ``(n,)`` float, natural axis order.

        Returns:
            ``(N, m)`` (or ``(m,)``) actions in natural order, dtype and device of ``states``;
            discrete action axes carry their values.
        """
        single = isinstance(states, torch.Tensor) and states.ndim == 1
        x = states.unsqueeze(0) if single else states
        check_tensor("states", x, (None, self.n_state), floating=True, finite=True)
        self._state_grid.check_discrete("states", x)
        prep = self._prepare(x.device, x.dtype)
        out = torch.empty(x.shape[0], self.n_action, dtype=x.dtype, device=x.device)
        # Chunks of max_batch bound the search's working memory (it is many times the input's).
        for s in range(0, x.shape[0], self.max_batch):
            raw = x[s : s + self.max_batch]
            xs = self.project(raw) if self.project is not None else raw
            acts = argmax(prep, xs[:, self.state_order]).actions
            acts = acts.to(device=x.device, dtype=x.dtype)[:, self._action_inv]
            if self.admissible is not None:
                acts = self._enforce(raw, xs, acts)
            out[s : s + self.max_batch] = acts
        return out[0] if single else out

    def _action_table(self, device: torch.device, dtype: torch.dtype):
        """Every node of the action grid and the action-side factor of ``A`` over them.

        Returns ``(actions (M, m) natural order, suffix (r, M))``: ``A(s, a_j)`` at the state's
        row vector ``v`` (the state cores contracted, ``(r,)``) is ``v @ suffix[:, j]``.
        """
        key = (str(device), dtype)
        tab = self._all_actions.get(key)
        if tab is None:
            a = self._advantage(device, dtype)
            n = self.n_state
            axes = a.grid.axes[n:]
            idx = torch.cartesian_prod(*[torch.arange(ax.n) for ax in axes]).reshape(-1, len(axes))
            vals = torch.stack([ax.values(idx[:, j], dtype=dtype) for j, ax in enumerate(axes)], 1)
            suffix = a.cores[n]
            for core in a.cores[n + 1 :]:
                r0 = suffix.shape[0]
                suffix = (suffix.reshape(-1, core.shape[0]) @ core.reshape(core.shape[0], -1))
                suffix = suffix.reshape(r0, -1, core.shape[2])
            tab = (vals[:, self._action_inv].to(device), suffix[:, :, 0])
            self._all_actions[key] = tab
        return tab

    def _scores(self, x: torch.Tensor) -> torch.Tensor:
        """``A`` at every action node for projected states ``x (k, n)`` -> ``(k, M)``."""
        a = self._advantage(x.device, x.dtype)
        _, suffix = self._action_table(x.device, x.dtype)
        xs = x[:, self.state_order].to(a.dtype)
        v = torch.ones(x.shape[0], 1, dtype=a.dtype, device=a.device)
        for k in range(self.n_state):
            i0, i1, w = a.grid.axes[k].locate(xs[:, k], "clamp")
            v = torch.bmm(v.unsqueeze(1), point_slices(a.cores[k], i0, i1, w)).squeeze(1)
        return v @ suffix

    def _enforce(self, raw: torch.Tensor, x: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """Replace inadmissible actions by the best admissible action node (exact scores)."""
        table, _ = self._action_table(x.device, x.dtype)
        return enforce(self.admissible, raw, acts, lambda rows: self._scores(x[rows]), table,
                       max_pairs=self.max_batch)

    __call__ = act

    def advantage(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``A(s, a)`` interpolated, ``(N, n), (N, m) -> (N,)`` (natural orders)."""
        from ..tt.evaluate import eval_points

        check_tensor("states", states, (None, self.n_state), floating=True)
        check_tensor("actions", actions, (states.shape[0], self.n_action), floating=True)
        self._state_grid.check_discrete("states", states)
        self._action_grid.check_discrete("actions", actions)
        a = self._advantage(states.device, states.dtype)
        order_a = list(self.solution.action_order)
        pts = torch.cat([states[:, self.state_order], actions[:, order_a]], dim=1)
        return eval_points(a, pts, out_of_range="clamp", max_batch=self.max_batch)
