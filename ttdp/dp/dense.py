"""Dense value iteration on the full grid: the independent reference for small problems.

Every state node and every action node is enumerated; next states go through the problem's
``project`` and the same multilinear interpolation the TT solver uses (continuous axes
interpolate, periodic axes wrap, discrete axes look up exactly, points outside the grid are
clamped). The transition table (reward, interpolation corners and weights of every
state-action pair) is built once in chunks of ``max_batch`` pairs; its size is what limits the
dense method, and :class:`DenseTooLarge` is raised before allocating a table over
``memory_limit`` bytes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import torch

from .._validate import check_int, check_positive, check_tensor
from ..tt.grid import Grid
from .history import SolveStop
from .problem import Problem, RewardScaling

__all__ = [
    "DenseConfig",
    "DenseSolution",
    "DenseTooLarge",
    "DensePolicy",
    "dense_value_iteration",
    "interpolation_corners",
    "interpolate_dense",
    "table_bytes",
]


class DenseTooLarge(MemoryError):
    """The dense transition table would exceed the memory limit."""


@dataclass(frozen=True)
class DenseConfig:
    """Settings of dense value iteration.

    Attributes:
        max_iterations: most greedy (policy-improvement) sweeps.
        tol: stop when ``max|V_new - V| <= tol * max(1, max|V|)`` after a greedy sweep.
        n_eval: value sweeps per greedy sweep; the extra ``n_eval - 1`` use the fixed greedy
            policy (modified policy iteration). 1 is plain value iteration; the fixed point is
            the same for every value.
        reward_scaling: ``NONE`` (reward as is) or ``DT`` (reward times ``dt``).
        max_batch: state-action pairs processed at once while building the table.
        memory_limit: bytes the transition table may take.
        dtype: float dtype of values and weights.
        device: where the table lives (``None``: CPU).
    """

    max_iterations: int = 5000
    tol: float = 1e-9
    n_eval: int = 1
    reward_scaling: RewardScaling = RewardScaling.NONE
    max_batch: int = 2**18
    memory_limit: int = 8 * 2**30
    dtype: torch.dtype = torch.float64
    device: str | None = None

    def __post_init__(self) -> None:
        check_int("max_iterations", self.max_iterations, minimum=1)
        check_positive("tol", self.tol, allow_zero=True)
        check_int("n_eval", self.n_eval, minimum=1)
        object.__setattr__(self, "reward_scaling", RewardScaling(self.reward_scaling))
        check_int("max_batch", self.max_batch, minimum=1)
        check_int("memory_limit", self.memory_limit, minimum=1)
        if self.dtype not in (torch.float32, torch.float64):
            raise ValueError(
                f"argument 'dtype': expected torch.float32 or float64, got {self.dtype}"
            )


@dataclass
class DenseSolution:
    """Result of :func:`dense_value_iteration`.

    Attributes:
        values: value function on the state grid, shape ``state_grid.shape`` (natural order).
        policy_index: ``(S,)`` long, flat index (C order) into the action grid of the greedy
            action at each flat state index.
        policy: ``(S, m)`` greedy actions (grid values) at each flat state index.
        iterations: greedy sweeps done.
        residual: last ``max|V_new - V|``.
        stop_reason: :class:`SolveStop`.
        seconds: wall time (table build included).
        table_bytes: bytes of the transition table.
        fingerprint: the problem's fingerprint.
    """

    values: torch.Tensor
    policy_index: torch.Tensor
    policy: torch.Tensor
    iterations: int
    residual: float
    stop_reason: SolveStop
    seconds: float
    table_bytes: int
    fingerprint: str


def _strides(shape: tuple[int, ...], device: torch.device) -> torch.Tensor:
    st = [1] * len(shape)
    for k in range(len(shape) - 2, -1, -1):
        st[k] = st[k + 1] * shape[k + 1]
    return torch.tensor(st, dtype=torch.long, device=device)


def _n_corners(grid: Grid) -> int:
    return 2 ** sum(1 for a in grid.axes if not a.is_discrete)


def interpolation_corners(grid: Grid, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat node indices and weights of multilinear interpolation at points.

    Args:
        grid: the grid (natural order); a dense tensor on it is indexed in C order.
        points: ``(N, d)`` float, clamped into the grid, periodic axes wrapped.

    Returns:
        ``(idx, w)``: ``(N, C)`` long flat indices and ``(N, C)`` weights (dtype of points)
        with ``f(x) = sum_c w[:, c] f.flatten()[idx[:, c]]``; ``C = 2**(continuous axes)``.
    """
    i0, i1, w = grid.locate(points, "clamp")
    strides = _strides(grid.shape, points.device)
    base = (i0 * strides).sum(1)
    n = points.shape[0]
    idx = base.unsqueeze(1)
    wt = torch.ones(n, 1, dtype=points.dtype, device=points.device)
    for k, ax in enumerate(grid.axes):
        if ax.is_discrete:
            continue
        step = ((i1[:, k] - i0[:, k]) * strides[k]).unsqueeze(1)
        wk = w[:, k].unsqueeze(1)
        idx = torch.cat([idx, idx + step], dim=1)
        wt = torch.cat([wt * (1 - wk), wt * wk], dim=1)
    return idx, wt


def interpolate_dense(values: torch.Tensor, grid: Grid, points: torch.Tensor) -> torch.Tensor:
    """Multilinear interpolation of a dense tensor on ``grid`` at ``(N, d)`` points -> ``(N,)``."""
    idx, w = interpolation_corners(grid, points.to(values.dtype))
    return (values.reshape(-1)[idx] * w).sum(1)


def table_bytes(problem: Problem, dtype: torch.dtype = torch.float64) -> int:
    """Bytes of the dense transition table of ``problem`` (reward + corners + weights)."""
    s = _numel(problem.state_grid.shape)
    a = _numel(problem.action_grid.shape)
    c = _n_corners(problem.state_grid)
    fb = torch.finfo(dtype).bits // 8
    return s * a * (fb + c * (8 + fb))


def _numel(shape: tuple[int, ...]) -> int:
    out = 1
    for n in shape:
        out *= n
    return out


def _build_table(problem: Problem, cfg: DenseConfig, device: torch.device):
    sg, ag = problem.state_grid, problem.action_grid
    s_n, a_n, c = _numel(sg.shape), _numel(ag.shape), _n_corners(sg)
    need = table_bytes(problem, cfg.dtype)
    if need > cfg.memory_limit:
        raise DenseTooLarge(
            f"dense table for problem '{problem.name}' needs {need / 2**30:.2f} GiB "
            f"({s_n} states x {a_n} actions x {c} corners), over memory_limit "
            f"{cfg.memory_limit / 2**30:.2f} GiB"
        )
    scale = cfg.reward_scaling.factor(problem.dt)
    reward = torch.empty(s_n * a_n, dtype=cfg.dtype, device=device)
    idx = torch.empty(s_n * a_n, c, dtype=torch.long, device=device)
    wts = torch.empty(s_n * a_n, c, dtype=cfg.dtype, device=device)
    s_strides = _strides(sg.shape, device)
    a_strides = _strides(ag.shape, device)
    s_shape = torch.tensor(sg.shape, device=device)
    a_shape = torch.tensor(ag.shape, device=device)
    total = s_n * a_n
    for start in range(0, total, cfg.max_batch):
        flat = torch.arange(start, min(total, start + cfg.max_batch), device=device)
        si_flat, ai_flat = flat // a_n, flat % a_n
        si = (si_flat.unsqueeze(1) // s_strides) % s_shape
        ai = (ai_flat.unsqueeze(1) // a_strides) % a_shape
        states = sg.values(si, dtype=cfg.dtype)
        actions = ag.values(ai, dtype=cfg.dtype)
        base, nxt = problem.backup_terms(states, actions, scale)
        i, w = interpolation_corners(sg, nxt)
        # gamma lives in the weights: V(s) <- max_a base + sum_c w_c V[i_c]
        reward[flat] = base
        idx[flat] = i
        wts[flat] = w * problem.gamma
    return reward.view(s_n, a_n), idx.view(s_n, a_n, c), wts.view(s_n, a_n, c), need


def dense_value_iteration(
    problem: Problem, config: DenseConfig | None = None, *, initial: torch.Tensor | None = None
) -> DenseSolution:
    """Value iteration over every grid state and action (the dense reference).

    ``V(s) <- max_a [k R(s, a) + gamma * V(project(step(s, a)))]`` with ``V``
    interpolated on the state grid, ``k = 1`` or ``dt`` by ``config.reward_scaling``; with
    ``n_eval > 1`` each greedy sweep is followed by ``n_eval - 1`` sweeps under the fixed greedy
    policy.

    Args:
        problem: the problem (its natural axis order is used; TT order plays no role).
        config: :class:`DenseConfig` (default settings if ``None``).
        initial: optional starting values, shape ``state_grid.shape`` (default zeros).

    Returns:
        :class:`DenseSolution`.

    Raises:
        DenseTooLarge: the transition table exceeds ``config.memory_limit``.
    """
    cfg = config or DenseConfig()
    t0 = time.perf_counter()
    device = torch.device(cfg.device) if cfg.device is not None else torch.device("cpu")
    reward, idx, wts, nbytes = _build_table(problem, cfg, device)
    s_n, a_n, _ = idx.shape
    if initial is None:
        v = torch.zeros(s_n, dtype=cfg.dtype, device=device)
    else:
        check_tensor("initial", initial, problem.state_grid.shape, floating=True, finite=True)
        v = initial.to(device=device, dtype=cfg.dtype).reshape(-1).clone()
    rows = torch.arange(s_n, device=device)
    # Chunk the (S, A, C) gather so the temporary stays near max_batch pairs.
    chunk = max(1, cfg.max_batch // a_n)
    best = torch.zeros(s_n, dtype=torch.long, device=device)
    residual = float("inf")
    stop = SolveStop.MAX_ITERATIONS
    it = 0
    while it < cfg.max_iterations:
        it += 1
        v_new = torch.empty_like(v)
        for s in range(0, s_n, chunk):
            e = min(s_n, s + chunk)
            q = reward[s:e] + (v[idx[s:e]] * wts[s:e]).sum(-1)
            v_new[s:e], best[s:e] = q.max(dim=1)
        residual = float((v_new - v).abs().max())
        v = v_new
        if residual <= cfg.tol * max(1.0, float(v.abs().max())):
            stop = SolveStop.CONVERGED
            break
        if cfg.n_eval > 1:
            r_pi = reward[rows, best]
            i_pi, w_pi = idx[rows, best], wts[rows, best]
            for _ in range(cfg.n_eval - 1):
                v = r_pi + (v[i_pi] * w_pi).sum(-1)
    a_strides = _strides(problem.action_grid.shape, device)
    a_shape = torch.tensor(problem.action_grid.shape, device=device)
    ai = (best.unsqueeze(1) // a_strides) % a_shape
    policy = problem.action_grid.values(ai, dtype=cfg.dtype)
    return DenseSolution(
        values=v.view(problem.state_grid.shape),
        policy_index=best,
        policy=policy,
        iterations=it,
        residual=residual,
        stop_reason=stop,
        seconds=time.perf_counter() - t0,
        table_bytes=nbytes,
        fingerprint=problem.fingerprint,
    )


class DensePolicy:
    """Greedy feedback policy from a dense value function.

    ``act(s) = argmax_a [k R(s, a) + gamma V(project(step(s, a)))]`` over every action node,
    with ``V`` interpolated at off-grid states (one-step lookahead on the model).
    """

    def __init__(
        self,
        problem: Problem,
        solution: DenseSolution,
        *,
        reward_scaling: RewardScaling = RewardScaling.NONE,
        max_batch: int = 2**18,
    ) -> None:
        if solution.fingerprint != problem.fingerprint:
            raise ValueError(
                "argument 'solution': it was computed for another problem "
                f"(fingerprint {solution.fingerprint}, problem has {problem.fingerprint})"
            )
        self.problem = problem
        self.values = solution.values
        self.scale = RewardScaling(reward_scaling).factor(problem.dt)
        self.max_batch = check_int("max_batch", max_batch, minimum=1)
        ag = problem.action_grid
        a_n = _numel(ag.shape)
        a_strides = _strides(ag.shape, torch.device("cpu"))
        ai = (torch.arange(a_n).unsqueeze(1) // a_strides) % torch.tensor(ag.shape)
        self._actions = ag.values(ai)  # (A, m) float64

    def act(self, states: torch.Tensor) -> torch.Tensor:
        """Greedy actions.

        Args:
            states: ``(N, n)`` or ``(n,)`` float, natural order.

        Returns:
            ``(N, m)`` (or ``(m,)``) actions, dtype and device of ``states``.
        """
        single = states.ndim == 1
        x = states.unsqueeze(0) if single else states
        check_tensor("states", x, (None, self.problem.n_state), floating=True, finite=True)
        dt, dev = x.dtype, x.device
        vals = self.values.to(device=dev, dtype=dt)
        acts = self._actions.to(device=dev, dtype=dt)
        a_n = acts.shape[0]
        out = torch.empty(x.shape[0], acts.shape[1], dtype=dt, device=dev)
        chunk = max(1, self.max_batch // a_n)
        for s in range(0, x.shape[0], chunk):
            xs = x[s : s + chunk]
            b = xs.shape[0]
            ss = xs.repeat_interleave(a_n, dim=0)
            aa = acts.repeat(b, 1)
            base, nxt = self.problem.backup_terms(ss, aa, self.scale)
            q = base + self.problem.gamma * interpolate_dense(vals, self.problem.state_grid, nxt)
            out[s : s + b] = acts[q.view(b, a_n).argmax(dim=1)]
        return out[0] if single else out
