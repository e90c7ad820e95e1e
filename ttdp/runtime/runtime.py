"""PolicyRuntime: the lean deployable policy ``pi(s) = argmax_a A(s, a)`` over the action grid.

Everything that does not depend on the state is computed once, on load: the action-side cores
of the advantage TT are contracted over the whole action grid into one ``(r_s, P)`` matrix
``M`` (``r_s`` the TT rank between the last state axis and the first action axis, ``P`` the
number of action-grid combinations), next to a ``(P, m)`` table of the actions' values. A call
interpolates the state-side cores at the state (multilinear on continuous axes, periodic wrap,
exact on discrete axes, as :func:`ttdp.tt.eval_points`) into a row vector ``v``, then takes the
argmax of ``v @ M``: an exact enumeration of every action on the grid, the same answer as
:class:`ttdp.dp.Policy` with the brute-force :data:`ttdp.optim.EXACT` setting.

Method (``method="auto"``): the cost model of :mod:`ttdp.runtime.cost` predicts the seconds of
exact enumeration and of TTGO from the TT's shape; exact enumeration is taken when its
action-side matrix fits (``r_s * P <= EXACT_LIMIT``) and it is predicted no slower than TTGO for
one state. Measured in ``benchmarks/bench_policy.py`` (1 thread): for one state it was 5-40x
faster than TTGO (``Policy.act``) on the ``quick`` grid and on a paper-size one (50 x 50 x 4
actions, rank 100), since TTGO's search costs more operator dispatch than the whole product;
for 1,000 states on the paper-size grid it was 1.05-2.4x faster, and TTGO was optimal on only
85 % of the states. Larger action grids fall back to TTGO (:func:`ttdp.optim.argmax` with the
policy's TTGO settings), which is not exact: :attr:`method` and :attr:`method_reason` say which
is in use and why. The action side and the TTGO fallback are :mod:`ttdp.runtime._actions`.

One-state search (``search="auto"``): on a large action grid the one-state path may replace the
full ``v @ M`` by the exact pruned enumeration of :mod:`ttdp.runtime._prune` (bounds on blocks
of neighbouring actions, then exact scores of the few actions that can be the maximum: the same
argmax). It is taken when the action-side matrix holds at least
:data:`~ttdp.runtime._prune.PRUNE_MIN` elements and the cost model, fed with the pruner's counts
on seeded sample states, predicts it at most :data:`~ttdp.runtime.cost.PRUNE_WIN` times the full
product; ``search="pruned"`` or ``"full"`` forces either. :meth:`search_plan` (and
:meth:`describe`) say which is used, and why. The one-state path itself
(:mod:`ttdp.runtime._single`: a leading two-axis table, one GEMV per further axis) is what
``act`` runs for one CPU state, without torch.

Batch search: the CPU batch path (:mod:`ttdp.runtime._cpu`) may take the argmax with the same
pruner over many states at once (:meth:`~ttdp.runtime._prune.Pruner.best_many`: GEMMs for the
bounds, gathers for the few candidates), where :func:`ttdp.runtime.cost.batch_prune_wins`
predicts it faster than the full ``(B, r_s) @ (r_s, P)`` product from the pruner's counts on
the sample states (the ``paper`` preset's policy: 5 of 400 blocks kept); :meth:`batch_plan`
says which. ``search="full"`` or ``"pruned"`` forces both paths.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from .._validate import check_tensor
from ..dp.constraint import enforce
from ..tt.grid import Grid
from ._actions import TTGOFallback, action_table, contract_actions, predict_seconds, score_all
from ._batch import BatchTables, flops_per_state
from ._cpu import CpuPlan
from ._prune import PRUNE_MIN, Pruner, decide_batch_search, decide_search
from ._single import (
    AxisLookup,
    SinglePath,
    StateFront,
    factored_actions,
    factored_wins,
    finite_floats,
)
from .cost import choose
from .projection import Projection, check_projection, project_array, project_batch

__all__ = ["PolicyRuntime", "EXACT_LIMIT", "PRUNE_MIN"]

#: Largest ``r_s * P`` (elements of the action-side matrix) solved by exact enumeration.
EXACT_LIMIT = 2**24
#: Float64 bytes of the action-side matrix above which the one-state path may use its
#: factored form (about the per-core L2 cache).
SINGLE_DENSE_BYTES = 2**21
_METHODS = ("auto", "exact", "ttgo")
_SEARCHES = ("auto", "full", "pruned")
# Batches up to this size go through the scalar path, one state at a time.
_SCALAR_MAX = 4

PathLike = str | os.PathLike


def _is_perm(order: Any, n: int) -> bool:
    return isinstance(order, (list, tuple)) and sorted(order) == list(range(n))


class PolicyRuntime:
    """A deployable TT policy (build with :meth:`load` or :meth:`from_solution`).

    Args:
        cores: advantage TT cores in TT order (state axes first, then action axes), float.
        state_grid, action_grid: grids in natural order.
        state_order, action_order: TT variable order (TT axis ``j`` is natural axis
            ``order[j]``), as :class:`ttdp.dp.Solution` records them.
        projection: per natural state axis clamp / wrap / none (see
            :mod:`ttdp.runtime.projection`), applied before the lookup.
        meta: description carried along (from the policy file).
        method: ``"auto"`` (exact when ``r_s * P <= EXACT_LIMIT``), ``"exact"`` or ``"ttgo"``.
        search: the exact method's action side, one state and CPU batch: ``"auto"`` (a cost
            model per path), ``"full"`` (every action's score) or ``"pruned"``
            (:mod:`ttdp.runtime._prune`); the same actions either way.
        ttgo: TTGO settings for the ``"ttgo"`` method (default :data:`ttdp.optim.POLICY`).
        admissible: optional ``admissible(states (N, n), actions (N, m)) -> (N,) bool``
            (natural order, unprojected states), e.g. :meth:`ttdp.dp.Problem.admissible`: a
            state whose best action is not admissible gets its best admissible one, from the
            same exact scores (as :class:`ttdp.dp.Policy` with ``admissible``; with TTGO the
            scores of those states' every action are evaluated from the TT). A policy file
            carries it only as data (:attr:`domain`: it needs the model);
            ``ttdp.deploy.load_policy_file`` rebuilds it. Calls then go through the batch path
            (the check is a batched model call).
    """

    def __init__(self, cores: list[torch.Tensor], state_grid: Grid, action_grid: Grid,
                 state_order: tuple[int, ...], action_order: tuple[int, ...], *,
                 projection: Any = None, meta: dict | None = None, method: str = "auto",
                 ttgo: Any = None, admissible: Any = None, search: str = "auto") -> None:
        ns, na = state_grid.d, action_grid.d
        if not _is_perm(list(state_order), ns) or not _is_perm(list(action_order), na):
            raise ValueError(f"argument 'state_order'/'action_order': expected permutations of "
                             f"range({ns}) and range({na}), got {state_order}, {action_order}")
        if method not in _METHODS:
            raise ValueError(f"argument 'method': expected one of {_METHODS}, got {method!r}")
        if search not in _SEARCHES:
            raise ValueError(f"argument 'search': expected one of {_SEARCHES}, got {search!r}")
        self.search = search
        if admissible is not None and not callable(admissible):
            raise TypeError("argument 'admissible': expected a callable or None")
        self.admissible = admissible
        self.state_grid, self.action_grid = state_grid, action_grid
        self.state_order, self.action_order = tuple(state_order), tuple(action_order)
        self.state_grid_tt = Grid(tuple(state_grid.axes[i] for i in self.state_order))
        self.action_grid_tt = Grid(tuple(action_grid.axes[i] for i in self.action_order))
        shape = self.state_grid_tt.shape + self.action_grid_tt.shape
        got = tuple(int(c.shape[1]) for c in cores)
        if got != shape:
            raise ValueError(f"argument 'cores': TT shape {got} does not match the grids "
                             f"{shape} (TT order)")
        for k, c in enumerate(cores):
            if not bool(torch.isfinite(c).all()):
                raise ValueError(f"argument 'cores': core {k} holds NaN or inf")
        from ..tt.tensor import TT

        TT(list(cores))  # validates ranks and dtype consistency
        self.cores = [c.detach().to("cpu") for c in cores]
        self.projection: Projection = check_projection(projection, ns)
        self.meta = dict(meta or {})
        inv = [0] * na
        for j, i in enumerate(self.action_order):
            inv[i] = j
        self._action_inv = inv
        self.rank = int(self.cores[ns].shape[0])
        self.n_actions = int(np.prod(self.action_grid_tt.shape))
        self.predicted = self._predict(torch.finfo(self.cores[0].dtype).bits // 8,
                                       getattr(ttgo, "k", 10))
        auto, why = choose(self.predicted, self.rank * self.n_actions, EXACT_LIMIT)
        self.method_reason = why if method == "auto" else f"method {method!r} requested"
        self.method = auto if method == "auto" else method
        self._ttgo = TTGOFallback(self.cores, self.state_grid_tt + self.action_grid_tt, ns, ttgo,
                                  inv)
        if self.method == "exact":
            self.action_matrix = self._contract_actions()
            self.action_table = self._table()
        self._batch: dict[tuple[str, torch.dtype], BatchTables] = {}
        self._cpu: dict[torch.dtype, CpuPlan] = {}
        self._single: dict[torch.dtype, SinglePath] = {}
        self._plans: dict[torch.dtype, tuple[Pruner | None, dict]] = {}
        self._prune_base: dict = {}  # the pruner's dtype-independent parts
        self._batch_plans: dict = {}  # dtype -> (Pruner or None, report) of the batch path
        self._lookups = [AxisLookup(a) for a in self.state_grid_tt.axes]
        # discrete state axes accept only their own values (no snapping to the nearest)
        self._discrete = [k for k, a in enumerate(state_grid.axes) if a.is_discrete]
        self._front = StateFront(state_grid, self.projection, self.state_order)
        self._choice_arrays = {k: np.asarray(state_grid.axes[k].nodes, dtype=np.float64)
                               for k in self._discrete}

    # ----- construction -------------------------------------------------------------------
    @classmethod
    def load(cls, path: PathLike, *, method: str = "auto", admissible: Any = None,
             search: str = "auto") -> PolicyRuntime:
        """Read a ``.ttdp`` policy file (see :mod:`ttdp.runtime.fileformat`).

        A file may declare a domain constraint (:attr:`domain`, e.g. the pushing task's: no
        action whose step leaves the block domain). Evaluating it needs the system's model,
        which this layer does not import: pass ``admissible``, or load with
        ``ttdp.deploy.load_policy_file``, which rebuilds it from the file. Without either the
        runtime acts unconstrained and :attr:`domain_enforced` is False.

        Raises:
            PolicyFileError: (one line) missing, corrupt or foreign file.
        """
        from .export import runtime_from_file

        return runtime_from_file(path, method=method, admissible=admissible, search=search)

    @classmethod
    def from_solution(cls, solution: Any, *, projection: Any = None,
                      method: str = "auto", admissible: Any = None,
                      search: str = "auto") -> PolicyRuntime:
        """The runtime of a :class:`ttdp.dp.Solution` in memory (no file round trip)."""
        return cls(list(solution.A.cores), solution.state_grid, solution.action_grid,
                   solution.state_order, solution.action_order, projection=projection,
                   method=method, ttgo=solution.config.ttgo, admissible=admissible,
                   search=search)

    def _contract_actions(self) -> torch.Tensor:
        return contract_actions(self.cores[self.n_state :])  # (r_s, P)

    def _table(self) -> torch.Tensor:
        return action_table(self.action_grid_tt, self._action_inv)  # (P, m), natural order

    # ----- properties ---------------------------------------------------------------------
    @property
    def n_state(self) -> int:
        return self.state_grid.d

    @property
    def n_action(self) -> int:
        return self.action_grid.d

    @property
    def domain(self) -> dict | None:
        """The domain constraint the policy file declares (JSON data), or None."""
        d = self.meta.get("domain")
        return d if isinstance(d, dict) else None

    @property
    def domain_enforced(self) -> bool:
        """True when actions are restricted by an ``admissible`` rule."""
        return self.admissible is not None

    def describe(self) -> dict[str, Any]:
        """Method, sizes, ranks and the domain constraint's state (for reports)."""
        dom = ("enforced" if self.admissible is not None else
               "declared, not enforced" if self.domain is not None else "none")
        return {"method": self.method, "method_reason": self.method_reason,
                "predicted_seconds": dict(self.predicted), "domain_constraint": dom,
                "state_grid": list(self.state_grid.shape),
                "action_grid": list(self.action_grid.shape), "action_combinations":
                self.n_actions, "rank_at_split": self.rank,
                "ranks": [1] + [int(c.shape[2]) for c in self.cores],
                "one_state_search": ({str(d).replace("torch.", ""): self.search_plan(d)
                                      for d in (torch.float64, torch.float32)}
                                     if self.method == "exact" else None),
                "batch_search": ({str(d).replace("torch.", ""): self.batch_plan(d)
                                  for d in (torch.float64, torch.float32)}
                                 if self.method == "exact" else None),
                "multiply_adds_per_state": flops_per_state(self.cores[: self.n_state],
                                                           self.n_actions)}

    # ----- acting -------------------------------------------------------------------------
    def _single_path(self, dtype: torch.dtype) -> SinglePath:
        sp = self._single.get(dtype)
        if sp is None:
            npd = np.float32 if dtype == torch.float32 else np.float64
            cores = [c.to(torch.float64).numpy() for c in self.cores[: self.n_state]]
            mat = self._search(dtype)[0]
            if mat is None:
                mat = self._single_matrix()
                mat = (tuple(m.numpy().astype(npd) for m in mat) if isinstance(mat, tuple)
                       else mat.numpy().astype(npd))
            sp = SinglePath(cores, self._lookups, mat, self.action_table.numpy().astype(npd),
                            npd)
            self._single[dtype] = sp
        return sp

    def search_plan(self, dtype: torch.dtype = torch.float64) -> dict[str, Any]:
        """How the exact method's one-state path scores the actions in ``dtype``:
        ``{"search": "full" | "pruned", "reason", ...}`` with, where the cost model ran, the
        predicted seconds of both (``"predicted_seconds"``) and the pruner's basis rank, blocks
        and mean counts on the sample states. Decided on first use (the pruner's tables and
        its calibration: a fraction of a second on the paper's grid)."""
        if self.method != "exact":
            raise ValueError(f"this runtime uses method {self.method!r}; the one-state search "
                             f"is part of 'exact'")
        return dict(self._search(dtype)[1])

    def _search(self, dtype: torch.dtype) -> tuple[Pruner | None, dict[str, Any]]:
        plan = self._plans.get(dtype)
        if plan is None:
            r_s, n1, r1 = (int(v) for v in self.cores[self.n_state].shape)
            full = (r_s * n1 * r1 + r1 * (self.n_actions // n1) if self._factored_wins()
                    else self.rank * self.n_actions)  # elements a full product reads
            plan = self._plans[dtype] = decide_search(
                self.search, self.action_matrix, self.action_grid_tt,
                self.cores[: self.n_state], self._lookups, full, dtype, self._prune_base)
        return plan

    def batch_plan(self, dtype: torch.dtype = torch.float64) -> dict[str, Any]:
        """How the exact method's CPU batch path takes the argmax in ``dtype``:
        ``{"search": "full" | "pruned", "reason", ...}`` (the pruned search of
        :meth:`~ttdp.runtime._prune.Pruner.best_many`, chosen by
        :func:`ttdp.runtime.cost.batch_prune_wins` from the pruner's counts on the sample
        states; ``search="full"`` or ``"pruned"`` forces either). Decided on first use."""
        if self.method != "exact":
            raise ValueError(f"this runtime uses method {self.method!r}; the batch search "
                             f"is part of 'exact'")
        return dict(self._batch_search(dtype)[1])

    def _batch_search(self, dtype: torch.dtype) -> tuple[Pruner | None, dict[str, Any]]:
        plan = self._batch_plans.get(dtype)
        if plan is None:
            rep = self._search(dtype)[1]
            calibrated = self._prune_base.get(("calibrated", "float32" if dtype == torch.float32
                                               else "float64"))
            plan = self._batch_plans[dtype] = decide_batch_search(
                self.search, rep, calibrated, self.rank, self.n_actions)
        return plan

    def _predict(self, itemsize: int, beam: int) -> dict[str, float]:
        return predict_seconds(self.cores, self.state_grid_tt, self.n_actions,
                               factored=self._factored_wins(), itemsize=itemsize, beam=beam)

    def _factored_wins(self) -> bool:
        """The one-state path's action side in factored form (see :func:`factored_wins`)."""
        return self.n_action > 1 and factored_wins(self.cores[self.n_state].shape,
                                                   self.n_actions, SINGLE_DENSE_BYTES)

    def _single_matrix(self) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        """The action side of the one-state path: the ``(r_s, P)`` matrix, or its factored
        form where :func:`factored_wins` (see :class:`~ttdp.runtime._single.SinglePath`)."""
        if not self._factored_wins():
            return self.action_matrix
        return factored_actions(self.cores[self.n_state :])

    def act_one(self, state: Any, dtype: torch.dtype = torch.float64) -> np.ndarray:
        """One action for one state, through the scalar path (no torch dispatch).

        Args:
            state: ``n`` numbers in natural order (sequence, NumPy array or 1-D tensor).
            dtype: arithmetic dtype of the contraction (``torch.float64`` or ``float32``).

        Returns:
            ``(m,)`` NumPy array of the action in natural order (a fresh copy).
        """
        if self.method != "exact" or self.admissible is not None:
            t = torch.as_tensor(finite_floats(state, self.n_state), dtype=dtype)
            return self.act_batch(t.unsqueeze(0))[0].numpy()
        sp = self._single.get(dtype) or self._single_path(dtype)
        return sp.table[sp.best(self._front.tt_values(finite_floats(state, self.n_state)))].copy()

    def act_batch(self, states: torch.Tensor) -> torch.Tensor:
        """Actions for a batch of states.

        Args:
            states: ``(N, n)`` float tensor, natural order, finite.

        Returns:
            ``(N, m)`` actions in natural order, dtype and device of ``states``.
        """
        check_tensor("states", states, (None, self.n_state), floating=True, finite=True)
        cpu = states.device.type == "cpu"
        if cpu and self.method == "exact":
            return self._act_cpu(states)
        self.state_grid.check_discrete("states", states)
        x = project_batch(self.projection, states)[:, list(self.state_order)]
        if self.method == "ttgo":
            acts = self._act_ttgo(x)
            if self.admissible is not None:
                table = self._table().to(device=x.device, dtype=x.dtype)
                acts = self._enforce(states, acts, lambda rows: self._eval_all(x[rows], table),
                                     table)
            return acts
        tab = self._tables(x.device, x.dtype)
        acts = tab.table[tab.best(x)]
        if self.admissible is not None:
            acts = self._enforce(states, acts, lambda rows: tab.vectors(x[rows]) @ tab.matrix,
                                 tab.table)
        return acts

    def _cpu_input(self, states: torch.Tensor) -> tuple[CpuPlan, np.ndarray]:
        """The CPU plan for ``states``' dtype and the projected states in TT order (NumPy)."""
        dtype = torch.float64 if states.dtype == torch.float64 else torch.float32
        arr = states.detach().numpy() if states.dtype == dtype else (
            states.detach().to(dtype).numpy())
        for k in self._discrete:
            if not np.isin(arr[:, k], self._choice_arrays[k]).all():
                self.state_grid.check_discrete("states", states)  # raises, naming the row
        plan = self._cpu.get(dtype)
        if plan is None:
            pruner, rep = self._batch_search(dtype)
            plan = CpuPlan([c.to(torch.float64) for c in self.cores[: self.n_state]],
                           self.state_grid_tt, self.action_matrix, dtype, pruner,
                           rep.get("chunk", 1024), rep.get("max_kept"))
            self._cpu[dtype] = plan
        return plan, project_array(self.projection, arr, list(self.state_order))

    def _act_cpu(self, states: torch.Tensor) -> torch.Tensor:
        n = states.shape[0]
        if n <= _SCALAR_MAX and self.admissible is None:
            # a few states: the scalar path's fixed cost is ~10x below the batch path's
            rows = [self.act_one(r, states.dtype) for r in states.tolist()]
            out = torch.from_numpy(np.stack(rows)) if rows else torch.empty(0, self.n_action)
            return out.to(states.dtype)
        plan, x = self._cpu_input(states)
        table = self._cpu_table(plan)
        acts = torch.from_numpy(table[plan.best(x)])
        if self.admissible is not None:
            acts = self._enforce(states.to(acts.dtype), acts,
                                 lambda rows: torch.from_numpy(plan.scores(x[rows.numpy()])),
                                 torch.from_numpy(table))
        return acts if acts.dtype == states.dtype else acts.to(states.dtype)

    def _cpu_table(self, plan: CpuPlan) -> np.ndarray:
        t = getattr(plan, "table", None)
        if t is None:
            t = plan.table = self.action_table.numpy().astype(plan.npd)
        return t

    def _enforce(self, states: torch.Tensor, acts: torch.Tensor, scores, table: torch.Tensor
                 ) -> torch.Tensor:
        return enforce(self.admissible, states, acts, scores, table)

    def act(self, states: Any) -> Any:
        """Actions for one state or a batch.

        Args:
            states: ``(n,)`` (one state: the scalar path) or ``(N, n)`` (the batch path), as a
                torch tensor, a NumPy array or a sequence; natural order.

        Returns:
            ``(m,)`` or ``(N, m)`` actions in natural order: a tensor (dtype and device of
            ``states``) for tensor input, else a NumPy array.
        """
        scalar = self.method == "exact" and self.admissible is None
        if isinstance(states, torch.Tensor):
            if states.ndim != 1 or states.device.type != "cpu" or not scalar:
                return (self.act_batch(states.unsqueeze(0))[0] if states.ndim == 1
                        else self.act_batch(states))
            if states.dtype == torch.float64 or states.dtype == torch.float32:
                sp = self._single.get(states.dtype) or self._single_path(states.dtype)
                x = self._front.from_list(states.tolist())
                return torch.from_numpy(sp.table[sp.best(x)].copy())
            check_tensor("states", states, (self.n_state,), floating=True)
            return torch.from_numpy(self.act_one(states.tolist())).to(states.dtype)
        arr = np.asarray(states)
        if arr.dtype != np.float32 and arr.dtype != np.float64:
            arr = arr.astype(np.float64)
        dtype = torch.float32 if arr.dtype == np.float32 else torch.float64
        if arr.ndim == 1 and scalar:
            sp = self._single.get(dtype) or self._single_path(dtype)
            return sp.table[sp.best(self._front.from_list(arr.tolist()))].copy()
        if arr.ndim == 1 and self.admissible is None:
            return self.act_one(arr.tolist(), dtype)
        if arr.ndim == 1:
            return self.act_batch(torch.from_numpy(np.ascontiguousarray(arr[None])))[0].numpy()
        return self.act_batch(torch.from_numpy(np.ascontiguousarray(arr))).numpy()

    __call__ = act

    def scores(self, states: torch.Tensor) -> torch.Tensor:
        """``A(s, a)`` for every action of :attr:`action_table`: ``(N, n) -> (N, P)`` (exact
        method only; dtype and device of ``states``)."""
        check_tensor("states", states, (None, self.n_state), floating=True, finite=True)
        if self.method != "exact":
            raise ValueError(f"this runtime uses method {self.method!r}; scores need 'exact'")
        if states.device.type == "cpu":
            plan, x = self._cpu_input(states)
            return torch.from_numpy(plan.scores(x)).to(states.dtype)
        self.state_grid.check_discrete("states", states)
        x = project_batch(self.projection, states)[:, list(self.state_order)]
        tab = self._tables(x.device, x.dtype)
        return tab.vectors(x) @ tab.matrix

    def _tables(self, device: torch.device, dtype: torch.dtype) -> BatchTables:
        if self.method != "exact":
            raise ValueError(f"this runtime uses method {self.method!r}; scores need 'exact'")
        key = (str(device), dtype)
        t = self._batch.get(key)
        if t is None:
            ns = self.n_state
            t = BatchTables([c.to(torch.float64) for c in self.cores[:ns]], self.state_grid_tt,
                            self.action_matrix, self.action_table, device, dtype)
            self._batch[key] = t
        return t

    def _eval_all(self, x: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
        """``(k, n)`` projected states (TT order), ``(P, m)`` actions -> ``(k, P)`` TT values."""
        return score_all(self.cores, self.state_grid_tt + self.action_grid_tt,
                         self.action_order, x, table)

    def _act_ttgo(self, x: torch.Tensor) -> torch.Tensor:
        return self._ttgo.act(x)

    def __repr__(self) -> str:
        return (f"PolicyRuntime(method={self.method!r}, state_grid={self.state_grid.shape}, "
                f"action_grid={self.action_grid.shape}, rank_at_split={self.rank})")
