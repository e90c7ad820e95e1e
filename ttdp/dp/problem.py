"""Problem: the frozen description of a discounted optimal-control problem on a grid.

A problem says which states and actions exist (grids), how the system moves
(``step``), what it earns (``reward``), how far ahead it looks (``gamma``) and, optionally,
how next states are brought back onto the grid before values are looked up (``project``).
It also fixes the variable order of the tensor trains (which state axis comes first), since
TT ranks depend on it. Shapes, dtypes and finiteness are checked once, at construction, on a
small seeded probe batch.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum

import torch

from ..tt.grid import Grid

__all__ = [
    "Problem",
    "ProblemError",
    "RewardScaling",
    "NonFiniteError",
    "StepFn",
    "RewardFn",
    "ProjectFn",
    "ExitFn",
    "check_rewards",
    "check_next_states",
]

StepFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
RewardFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
ProjectFn = Callable[[torch.Tensor], torch.Tensor]
ExitFn = Callable[[torch.Tensor], torch.Tensor]
KeepFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]

_N_PROBE = 32


class RewardScaling(str, Enum):
    """How the per-step reward enters the Bellman backup.

    ``NONE``: ``R(s, a) + gamma V(f(s, a))``. ``DT``: ``dt R(s, a) + gamma V(f(s, a))``, as the
    authors' code does (the reward is then a rate, and values are integrals over time).
    """

    NONE = "none"
    DT = "dt"

    def factor(self, dt: float) -> float:
        """Multiplier applied to the reward: 1 or ``dt``."""
        return dt if self is RewardScaling.DT else 1.0


class ProblemError(ValueError):
    """A problem is ill-formed: wrong shapes or dtypes, bad grids, gamma or dt out of range."""


class NonFiniteError(ProblemError):
    """``step`` or ``reward`` produced NaN or inf; the message names the state and action."""


def _first_bad(x: torch.Tensor) -> int:
    bad = ~torch.isfinite(x)
    if bad.ndim > 1:
        bad = bad.any(dim=tuple(range(1, bad.ndim)))
    return int(bad.nonzero()[0, 0])


def check_rewards(
    name: str, r: torch.Tensor, states: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """Check a reward batch: shape ``(N,)``, floating, finite.

    Args:
        name: problem name (for the message).
        r: what ``reward`` returned.
        states: ``(N, n)`` the states it was called with.
        actions: ``(N, m)`` the actions it was called with.

    Returns:
        ``r`` unchanged.

    Raises:
        ProblemError: wrong type or shape. NonFiniteError: NaN or inf, naming the first bad pair.
    """
    n = states.shape[0]
    if not isinstance(r, torch.Tensor) or not r.is_floating_point():
        got = r.dtype if isinstance(r, torch.Tensor) else type(r).__name__
        raise ProblemError(f"problem '{name}': reward must return a floating tensor, got {got}")
    if tuple(r.shape) != (n,):
        raise ProblemError(
            f"problem '{name}': reward(states ({n}, {states.shape[1]}), actions ({n}, "
            f"{actions.shape[1]})) must return shape ({n},), got {tuple(r.shape)}"
        )
    if not bool(torch.isfinite(r).all()):
        i = _first_bad(r)
        raise NonFiniteError(
            f"problem '{name}': reward is {r[i].item()} at state {states[i].tolist()}, "
            f"action {actions[i].tolist()}"
        )
    return r


def check_next_states(
    name: str, s1: torch.Tensor, states: torch.Tensor, actions: torch.Tensor
) -> torch.Tensor:
    """Check a ``step`` batch: shape ``(N, n)`` like ``states``, floating, finite.

    Raises:
        ProblemError: wrong type or shape. NonFiniteError: NaN or inf, naming the first bad pair.
    """
    if not isinstance(s1, torch.Tensor) or not s1.is_floating_point():
        got = s1.dtype if isinstance(s1, torch.Tensor) else type(s1).__name__
        raise ProblemError(f"problem '{name}': step must return a floating tensor, got {got}")
    if s1.shape != states.shape:
        raise ProblemError(
            f"problem '{name}': step(states {tuple(states.shape)}, actions "
            f"{tuple(actions.shape)}) must return shape {tuple(states.shape)}, "
            f"got {tuple(s1.shape)}"
        )
    if not bool(torch.isfinite(s1).all()):
        i = _first_bad(s1)
        raise NonFiniteError(
            f"problem '{name}': step gives next state {s1[i].tolist()} at state "
            f"{states[i].tolist()}, action {actions[i].tolist()}"
        )
    return s1


def _check_order(what: str, order: Sequence[int] | None, d: int) -> tuple[int, ...]:
    if order is None:
        return tuple(range(d))
    msg = f"argument '{what}': expected a permutation of 0..{d - 1}, got {order!r}"
    try:
        out = tuple(int(i) for i in order)
    except (TypeError, ValueError):
        raise ProblemError(msg) from None
    if sorted(out) != list(range(d)):
        raise ProblemError(msg)
    return out


@dataclass(frozen=True, eq=False)
class Problem:
    """A discounted optimal-control problem on a state grid and an action grid.

    Attributes:
        name: identifier (part of the fingerprint that checkpoints are checked against).
        state_grid: ``n`` state axes in natural order (continuous, periodic or discrete).
        action_grid: ``m`` action axes in natural order (continuous or discrete).
        step: ``step(states (N, n), actions (N, m)) -> next_states (N, n)``; pure, batched,
            device and dtype of the inputs.
        reward: ``reward(states (N, n), actions (N, m)) -> (N,)`` per-step reward (maximised).
        gamma: discount factor in ``(0, 1)``.
        dt: time step of ``step`` [s] (used by the ``"dt"`` reward scaling and by rollouts).
        project: optional ``project(states (N, n)) -> (N, n)`` applied to next states before
            value lookups (clamp into the grid, wrap angles). Lookups also clamp and wrap on
            their own, so ``None`` is the identity.
        params: the system's frozen parameters; their ``repr`` enters the fingerprint.
        state_order: TT variable order of the states: TT axis ``j`` is natural state axis
            ``state_order[j]`` (default: natural order). Action axes always follow the states in
            the advantage TT (TTGO conditions on the leading state axes).
        action_order: TT order of the action axes, likewise.
        exits: optional ``exits(next_states (N, n)) -> (N,) bool``, on next states *before*
            projection: True where the system has left the domain it must stay in (an
            evaluation episode ends there as a failure). It does not enter the backup (values
            are looked up at the projected state); it makes such actions inadmissible for the
            policy (:meth:`admissible`, used by :class:`~ttdp.dp.Policy`). A grid cannot
            resolve a constraint that one step can cross (a few millimetres against centimetre
            nodes), so it is enforced where the decision is made: per state, at run time.
        keep: optional ``keep(states (N, n), next_states (N, n)) -> (N,) bool`` (next states
            before projection): the steps the policy may take, when that is stricter than not
            exiting (e.g. a safety band inside the domain edge) or depends on the current
            state. Replaces ``~exits`` in :meth:`admissible`; like ``exits``, not part of the
            backup or of the fingerprint.
        validate: run the probe check at construction (default true).
    """

    name: str
    state_grid: Grid
    action_grid: Grid
    step: StepFn
    reward: RewardFn
    gamma: float
    dt: float
    project: ProjectFn | None = None
    params: object = None
    state_order: tuple[int, ...] | None = None
    action_order: tuple[int, ...] | None = None
    exits: ExitFn | None = None
    keep: KeepFn | None = None
    validate: bool = field(default=True, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ProblemError(f"argument 'name': expected a non-empty str, got {self.name!r}")
        for what in ("state_grid", "action_grid"):
            if not isinstance(getattr(self, what), Grid):
                got = type(getattr(self, what)).__name__
                raise ProblemError(f"argument '{what}': expected a ttdp.tt.Grid, got {got}")
        for what in ("step", "reward"):
            if not callable(getattr(self, what)):
                raise ProblemError(f"argument '{what}': expected a callable")
        if self.project is not None and not callable(self.project):
            raise ProblemError("argument 'project': expected a callable or None")
        for what in ("exits", "keep"):
            if getattr(self, what) is not None and not callable(getattr(self, what)):
                raise ProblemError(f"argument '{what}': expected a callable or None")
        bad_gamma = f"argument 'gamma': expected a number in (0, 1), got {self.gamma!r}"
        try:
            g = float(self.gamma)
        except (TypeError, ValueError):
            raise ProblemError(bad_gamma) from None
        if not 0.0 < g < 1.0:
            raise ProblemError(bad_gamma)
        object.__setattr__(self, "gamma", g)
        bad_dt = f"argument 'dt': expected a finite number > 0, got {self.dt!r}"
        try:
            dt = float(self.dt)
        except (TypeError, ValueError):
            raise ProblemError(bad_dt) from None
        if not (math.isfinite(dt) and dt > 0):
            raise ProblemError(bad_dt)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(
            self, "state_order", _check_order("state_order", self.state_order, self.n_state)
        )
        object.__setattr__(
            self, "action_order", _check_order("action_order", self.action_order, self.n_action)
        )
        if self.validate:
            self._probe()

    # ----- sizes and TT order -------------------------------------------------------------
    @property
    def n_state(self) -> int:
        """Number of state axes ``n``."""
        return self.state_grid.d

    @property
    def n_action(self) -> int:
        """Number of action axes ``m``."""
        return self.action_grid.d

    @property
    def tt_state_grid(self) -> Grid:
        """The state grid in TT order."""
        return Grid(tuple(self.state_grid.axes[i] for i in self.state_order))

    @property
    def tt_action_grid(self) -> Grid:
        """The action grid in TT order."""
        return Grid(tuple(self.action_grid.axes[i] for i in self.action_order))

    @property
    def tt_joint_grid(self) -> Grid:
        """State axes then action axes, both in TT order (the advantage function's grid)."""
        return self.tt_state_grid + self.tt_action_grid

    def states_to_tt(self, states: torch.Tensor) -> torch.Tensor:
        """``(N, n)`` natural order -> TT order."""
        return states[:, list(self.state_order)]

    def states_from_tt(self, states: torch.Tensor) -> torch.Tensor:
        """``(N, n)`` TT order -> natural order."""
        return states[:, _inverse(self.state_order)]

    def actions_to_tt(self, actions: torch.Tensor) -> torch.Tensor:
        """``(N, m)`` natural order -> TT order."""
        return actions[:, list(self.action_order)]

    def actions_from_tt(self, actions: torch.Tensor) -> torch.Tensor:
        """``(N, m)`` TT order -> natural order."""
        return actions[:, _inverse(self.action_order)]

    def with_order(
        self, state_order: Sequence[int] | None = None, action_order: Sequence[int] | None = None
    ) -> Problem:
        """The same problem with another TT variable order (natural-order API unchanged)."""
        return Problem(
            self.name, self.state_grid, self.action_grid, self.step, self.reward, self.gamma,
            self.dt, self.project, self.params,
            tuple(state_order) if state_order is not None else self.state_order,
            tuple(action_order) if action_order is not None else self.action_order,
            self.exits, self.keep, validate=False,
        )

    # ----- checked calls ------------------------------------------------------------------
    def checked_step(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``step`` followed by shape and finiteness checks (natural order)."""
        return check_next_states(self.name, self.step(states, actions), states, actions)

    def checked_reward(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``reward`` followed by shape and finiteness checks (natural order)."""
        return check_rewards(self.name, self.reward(states, actions), states, actions)

    def projected(self, states: torch.Tensor) -> torch.Tensor:
        """``project(states)`` (identity if none), shape-checked."""
        if self.project is None:
            return states
        out = self.project(states)
        if not isinstance(out, torch.Tensor) or out.shape != states.shape:
            got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            raise ProblemError(
                f"problem '{self.name}': project must return shape {tuple(states.shape)}, got {got}"
            )
        return out

    def backup_terms(
        self, states: torch.Tensor, actions: torch.Tensor, scale: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The parts of a Bellman backup ``base + gamma * V(next)`` (natural order, checked).

        Args:
            states: ``(N, n)`` float; actions: ``(N, m)`` float.
            scale: reward multiplier (1 or ``dt``, the solver's reward scaling).

        Returns:
            ``base`` ``(N,)``: ``scale R(s, a)``; ``next`` ``(N, n)``: the projected next states
            (where ``V`` is looked up).
        """
        r = self.checked_reward(states, actions) * scale
        return r, self.projected(self.checked_step(states, actions))

    def admissible(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(N,)`` bool: the policy may take ``actions`` in ``states``: ``keep(states, next)``
        if given, else the step stays in the domain (all True without ``exits``). Natural
        order, ``(N, n)`` and ``(N, m)`` float."""
        if self.exits is None and self.keep is None:
            return torch.ones(states.shape[0], dtype=torch.bool, device=states.device)
        nxt = self.checked_step(states, actions)
        what = "keep" if self.keep is not None else "exits"
        out = self.keep(states, nxt) if self.keep is not None else self.exits(nxt)
        if (not isinstance(out, torch.Tensor) or out.dtype != torch.bool
                or tuple(out.shape) != (states.shape[0],)):
            got = (f"{out.dtype} {tuple(out.shape)}" if isinstance(out, torch.Tensor)
                   else type(out).__name__)
            raise ProblemError(
                f"problem '{self.name}': {what} must return a ({states.shape[0]},) bool tensor, "
                f"got {got}"
            )
        return out if self.keep is not None else ~out

    # ----- identity -----------------------------------------------------------------------
    def identity(self) -> dict:
        """JSON-able description: name, grids, gamma, dt, params repr, TT order."""
        return {
            "name": self.name,
            "state_grid": self.state_grid.to_dict(),
            "action_grid": self.action_grid.to_dict(),
            "gamma": self.gamma,
            "dt": self.dt,
            "params": repr(self.params),
            "state_order": list(self.state_order),
            "action_order": list(self.action_order),
            **({"exits": True} if self.exits is not None else {}),
        }

    @property
    def fingerprint(self) -> str:
        """SHA-256 (hex, 16 chars) of :meth:`identity`; equal problems have equal prints."""
        text = json.dumps(self.identity(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def _probe(self) -> None:
        gen = torch.Generator().manual_seed(0)
        n = _N_PROBE
        si = self.state_grid.random_indices(n, gen)
        ai = self.action_grid.random_indices(n, gen)
        states = self.state_grid.values(si)
        actions = self.action_grid.values(ai)
        try:
            s1 = self.step(states, actions)
        except Exception as e:  # the message must say which user function failed
            raise ProblemError(
                f"problem '{self.name}': step failed on a probe batch of states ({n}, "
                f"{self.n_state}) and actions ({n}, {self.n_action}): {e}"
            ) from e
        check_next_states(self.name, s1, states, actions)
        if s1.dtype != states.dtype:
            raise ProblemError(
                f"problem '{self.name}': step must keep the input dtype {states.dtype}, "
                f"got {s1.dtype}"
            )
        try:
            r = self.reward(states, actions)
        except Exception as e:
            raise ProblemError(
                f"problem '{self.name}': reward failed on a probe batch of states ({n}, "
                f"{self.n_state}) and actions ({n}, {self.n_action}): {e}"
            ) from e
        check_rewards(self.name, r, states, actions)
        if r.dtype != states.dtype:
            raise ProblemError(
                f"problem '{self.name}': reward must keep the input dtype {states.dtype}, "
                f"got {r.dtype}"
            )
        p = self.projected(s1)
        if not bool(torch.isfinite(p).all()):
            raise NonFiniteError(f"problem '{self.name}': project returned a non-finite state")


def _inverse(order: Sequence[int]) -> list[int]:
    inv = [0] * len(order)
    for j, i in enumerate(order):
        inv[i] = j
    return inv
