"""Executors: evaluate a batched transition function in chunks, in-process or on workers.

A :class:`~ttdp.dp.Problem` whose ``step`` is an expensive external simulator can spread each
batch that TT-Cross asks for over worker processes: :class:`DistributedStep` splits the batch
into chunks, sends them out through an executor, gathers the results in order and retries a
chunk whose worker failed (an exception, or a crashed process), up to ``max_retries`` times; a
chunk that still fails raises :class:`ExecutorError`, so no point is ever dropped.

Executors: :class:`InProcessExecutor` (no workers, the reference), :class:`PoolExecutor`
(local processes, ``spawn``), :class:`RayExecutor` (the ``ray`` extra; a local Ray by default
or an existing cluster's address). The function must be picklable, e.g. a module-level
function, a :func:`functools.partial` of one, or a small callable object; workers keep it (and
whatever it caches, such as a compiled simulator) between chunks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any, Protocol

import torch

from .._validate import check_int

__all__ = [
    "BatchFn",
    "Executor",
    "ExecutorError",
    "ExecutorStats",
    "InProcessExecutor",
    "PoolExecutor",
    "RayExecutor",
    "DistributedStep",
    "evaluate_chunked",
]

BatchFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""``fn(states (N, n), actions (N, m)) -> (N, k)`` float, CPU tensors."""


class ExecutorError(RuntimeError):
    """A chunk failed on every try (the message names the points and the last error)."""


class Executor(Protocol):
    """Submit chunks, collect them. ``collect`` returns the result or the exception."""

    workers: int

    def submit(self, fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> Any: ...

    def collect(self, handle: Any) -> torch.Tensor | BaseException: ...

    def recover(self) -> None:
        """Called after a failure, before resubmitting (e.g. rebuild a broken pool)."""
        ...

    def close(self) -> None: ...


def _call(fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return fn(states, actions)


def _worker_init() -> None:
    torch.set_num_threads(1)


class InProcessExecutor:
    """Runs each chunk at once in this process (the reference for the others)."""

    workers = 1

    def submit(self, fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> Any:
        try:
            return _call(fn, states, actions)
        except Exception as exc:  # reported like a worker's failure, then retried
            return exc

    def collect(self, handle: Any) -> torch.Tensor | BaseException:
        return handle

    def recover(self) -> None:
        pass

    def close(self) -> None:
        pass


class PoolExecutor:
    """A local pool of ``workers`` processes (``spawn`` start, one torch thread each).

    A crashed worker breaks a ``concurrent.futures`` pool; :meth:`recover` then starts a new
    pool, and the failed chunks are resubmitted.
    """

    def __init__(self, workers: int = 2) -> None:
        self.workers = check_int("workers", workers, minimum=1)
        self._pool = None

    def _get(self):
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context("spawn"), initializer=_worker_init
            )
        return self._pool

    def submit(self, fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> Future:
        try:
            return self._get().submit(_call, fn, states, actions)
        except Exception as exc:  # a pool broken by an earlier crash refuses new work
            f: Future = Future()
            f.set_exception(exc)
            return f

    def collect(self, handle: Future) -> torch.Tensor | BaseException:
        try:
            return handle.result()
        except Exception as exc:
            return exc

    def recover(self) -> None:
        from concurrent.futures.process import BrokenProcessPool

        pool = self._pool
        if pool is None:
            return
        probe = None
        try:
            probe = pool.submit(int, 0)
        except (BrokenProcessPool, RuntimeError):
            pass
        if probe is None or isinstance(probe.exception(), BrokenProcessPool):
            pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _ray_call(fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    torch.set_num_threads(1)
    return _call(fn, states, actions)


class RayExecutor:
    """Ray tasks (the ``ray`` extra), ``workers`` at a time, one CPU each.

    Args:
        workers: concurrent tasks; on a local Ray also the number of CPUs it is started with.
        address: an existing cluster (``"auto"`` or ``"ray://host:port"``); ``None`` starts a
            local Ray in this process if none is running.
        init_kwargs: further arguments of ``ray.init`` for a local start.
    """

    def __init__(
        self, workers: int = 2, address: str | None = None, init_kwargs: dict | None = None
    ) -> None:
        try:
            import ray
        except ModuleNotFoundError as exc:  # pragma: no cover - only without the extra
            raise ModuleNotFoundError(
                "RayExecutor needs the 'ray' extra: pip install -c constraints.txt -e '.[ray]'",
                name="ray",
            ) from exc
        self.workers = check_int("workers", workers, minimum=1)
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            opts = {"include_dashboard": False, "log_to_driver": False,
                    "configure_logging": False}  # fmt: skip
            if address is None:
                opts["num_cpus"] = self.workers
            ray.init(address=address, **{**opts, **(init_kwargs or {})})
            self._started = True
        # max_retries=0: the retry policy is ours (it also covers application errors)
        self._task = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
        self._fn_refs: dict[int, Any] = {}

    def submit(self, fn: BatchFn, states: torch.Tensor, actions: torch.Tensor) -> Any:
        ref = self._fn_refs.get(id(fn))
        if ref is None:  # ship the function once per executor, not once per chunk
            ref = self._fn_refs[id(fn)] = (self._ray.put(fn), fn)
        return self._task.remote(ref[0], states, actions)

    def collect(self, handle: Any) -> torch.Tensor | BaseException:
        try:
            return self._ray.get(handle)
        except Exception as exc:  # RayTaskError, WorkerCrashedError, ...
            return exc

    def recover(self) -> None:
        pass

    def close(self) -> None:
        self._fn_refs.clear()
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
            self._started = False


@dataclass
class ExecutorStats:
    """Counters of a :class:`DistributedStep` (points, chunks, retries, wall time [s])."""

    calls: int = 0
    points: int = 0
    chunks: int = 0
    retries: int = 0
    seconds: float = 0.0
    errors: list[str] = field(default_factory=list)


def evaluate_chunked(
    executor: Executor,
    fn: BatchFn,
    states: torch.Tensor,
    actions: torch.Tensor,
    *,
    chunk_size: int,
    max_retries: int = 2,
    stats: ExecutorStats | None = None,
) -> torch.Tensor:
    """``fn(states, actions)`` evaluated chunk by chunk through ``executor``, in order.

    Args:
        executor: where the chunks run.
        fn: ``fn(states (M, n), actions (M, m)) -> (M, k)`` on CPU tensors.
        states: ``(N, n)`` float; actions: ``(N, m)`` float.
        chunk_size: points per chunk (the last one may be shorter).
        max_retries: resubmissions of a failed chunk before giving up.
        stats: counters to update.

    Returns:
        ``(N, k)`` results on the device and in the dtype of ``states``.

    Raises:
        ExecutorError: a chunk failed ``1 + max_retries`` times, or returned a wrong shape.
    """
    check_int("chunk_size", chunk_size, minimum=1)
    check_int("max_retries", max_retries, minimum=0)
    n = states.shape[0]
    if actions.shape[0] != n:
        raise ValueError(
            f"argument 'actions': expected {n} rows like 'states', got {actions.shape[0]}"
        )
    st = stats if stats is not None else ExecutorStats()
    t0 = time.perf_counter()
    s_cpu, a_cpu = states.detach().cpu(), actions.detach().cpu()
    bounds = [(i, min(i + chunk_size, n)) for i in range(0, n, chunk_size)]
    results: list[torch.Tensor | None] = [None] * len(bounds)
    tries = [0] * len(bounds)
    pending = {j: executor.submit(fn, s_cpu[lo:hi], a_cpu[lo:hi]) for j, (lo, hi) in
               enumerate(bounds)}  # fmt: skip
    while pending:
        failed: dict[int, BaseException] = {}
        for j, h in pending.items():
            out = executor.collect(h)
            lo, hi = bounds[j]
            if not isinstance(out, BaseException) and (
                not isinstance(out, torch.Tensor) or out.shape[0] != hi - lo
            ):
                got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
                out = ExecutorError(f"chunk returned {got}, expected {hi - lo} rows")
            if isinstance(out, BaseException):
                failed[j] = out
            else:
                results[j] = out
        pending = {}
        if failed:
            executor.recover()
        for j, exc in failed.items():
            tries[j] += 1
            lo, hi = bounds[j]
            st.errors.append(f"points {lo}..{hi - 1}: {type(exc).__name__}: {exc}"[:300])
            if tries[j] > max_retries:
                raise ExecutorError(
                    f"points {lo}..{hi - 1} failed {tries[j]} times; last error: "
                    f"{type(exc).__name__}: {exc}"
                ) from exc
            st.retries += 1
            pending[j] = executor.submit(fn, s_cpu[lo:hi], a_cpu[lo:hi])
    st.calls += 1
    st.points += n
    st.chunks += len(bounds)
    st.seconds += time.perf_counter() - t0
    if not bounds:
        return states.new_zeros((0,) + tuple(states.shape[1:]))
    return torch.cat(results).to(device=states.device, dtype=states.dtype)


class DistributedStep:
    """A :data:`~ttdp.dp.problem.StepFn` that runs ``fn`` through an executor.

    Args:
        fn: picklable ``fn(states (M, n), actions (M, m)) -> next_states (M, n)``.
        executor: where it runs (default in-process).
        chunk_size: points per chunk; ``None`` splits each batch evenly over the workers.
        max_retries: resubmissions of a failed chunk.

    Attributes:
        stats: :class:`ExecutorStats` over all calls.
    """

    def __init__(
        self, fn: BatchFn, executor: Executor | None = None, *, chunk_size: int | None = None,
        max_retries: int = 2,
    ) -> None:  # fmt: skip
        if not callable(fn):
            raise TypeError(f"argument 'fn': expected a callable, got {type(fn).__name__}")
        self.fn = fn
        self.executor = executor if executor is not None else InProcessExecutor()
        self.chunk_size = None if chunk_size is None else check_int("chunk_size", chunk_size,
                                                                    minimum=1)  # fmt: skip
        self.max_retries = check_int("max_retries", max_retries, minimum=0)
        self.stats = ExecutorStats()

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        n = states.shape[0]
        cs = self.chunk_size or max(1, math.ceil(n / self.executor.workers))
        return evaluate_chunked(
            self.executor, self.fn, states, actions, chunk_size=cs,
            max_retries=self.max_retries, stats=self.stats,
        )  # fmt: skip
