"""MuJoCo as ``f(s, a)`` of the DP, memoised through the symmetry of the table plane.

A control step of :class:`~ttdp.sim.mujoco_step.MujocoStep` starts with the block at rest and
the pusher still, so nothing in it depends on where the block stands on the (infinite, uniform)
plane or which way it faces: the floor, the isotropic friction cones and the pusher (the same
mass, servo and range on both world axes) are invariant under translations of the plane and
rotations about the vertical. With the pusher given in the face frame, the step is

    ``f(s, a) = compose(s, g(p_x, p_y, face, v_n, v_t, c_n))``

where ``g`` is the MuJoCo step from the canonical pose ``s_x = s_y = s_theta = 0`` and
``compose`` rotates ``g``'s block displacement by ``s_theta``, adds it and the angle change to
the pose, and takes the new ``(p_x, p_y, face)`` as ``g`` returns them.
:class:`InvariantMujocoStep` canonicalises a batch, removes duplicates, serves keys seen before
from a memo (:class:`CanonicalTable`, keyed by the exact bits of the six values), runs only the
new keys in MuJoCo through a :class:`~ttdp.dp.executors.DistributedStep` (so a process pool or
Ray fills it in parallel) and composes. It is MuJoCo itself, not an interpolation: a query off
the grid is simply a miss. TT-Cross asks for ``f`` only at grid nodes (and TTGO returns action
nodes), so a training run needs at most ``|p_x| |p_y| |faces| |v_n| |v_t| |c_n|`` MuJoCo steps
(:meth:`InvariantMujocoStep.fill` computes them all up front; the table can be saved and
reloaded, see :meth:`CanonicalTable.save`).

The 90-degree symmetry of a square block is not used: it does not hold for the weighted block,
and the face stays part of the key. How close MuJoCo comes to the exact invariance (round-off in
the contact solver) is measured in ``tests/sim/test_mujoco_invariant.py`` and
``docs/mujoco.md``.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .._io import atomic_save
from ..dp.executors import DistributedStep, Executor
from ..systems.angles import wrap_angle
from ..systems.pusher_slider.params import PusherSliderParams
from .mujoco_model import DEFAULT_CONFIG, MujocoConfig
from .mujoco_step import MujocoStep

__all__ = ["CanonicalTable", "MemoStats", "InvariantMujocoStep", "canonical_keys",
           "grid_keys", "table_fingerprint"]

TABLE_FORMAT = "ttdp.mujoco_table/1"
_H0, _HMUL = np.uint64(0xCBF29CE484222325), np.uint64(0x100000001B3)  # FNV-1a constants


def _bits(keys: np.ndarray) -> np.ndarray:
    """``(M, 6)`` float64 -> ``(M, 6)`` uint64 (``+0.0`` for ``-0.0``, so equal values match)."""
    return np.ascontiguousarray(keys + 0.0).view(np.uint64)


def _hash(bits: np.ndarray) -> np.ndarray:
    """``(M, 6)`` uint64 -> ``(M,)`` uint64 (unsigned arithmetic wraps by definition)."""
    h = np.full(bits.shape[0], _H0, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for j in range(bits.shape[1]):
            h = (h ^ bits[:, j]) * _HMUL
            h ^= h >> np.uint64(29)
    return h


def canonical_keys(states: torch.Tensor, actions: torch.Tensor) -> np.ndarray:
    """``(N, 6), (N, 3) -> (N, 6)`` float64 keys ``[p_x, p_y, face, v_n, v_t, c_n]`` (faces
    rounded, as :class:`~ttdp.sim.mujoco.MujocoSimulator` reads them)."""
    s = states.detach().cpu().double().numpy()
    a = actions.detach().cpu().double().numpy()
    return np.stack([s[:, 3], s[:, 4], np.rint(s[:, 5]), a[:, 0], a[:, 1], np.rint(a[:, 2])],
                    axis=1)


def grid_keys(grids) -> np.ndarray:
    """All ``(K, 6)`` float64 canonical keys of a pushing grid: the product of the ``p_x, p_y,
    face`` state axes and the action axes (``K = |p_x| |p_y| |face| |v_n| |v_t| |c_n|``)."""
    axes = [grids.state.axes[i].nodes for i in (3, 4, 5)] + [ax.nodes for ax in grids.action.axes]
    mesh = np.meshgrid(*[np.asarray(n, dtype=np.float64) for n in axes], indexing="ij")
    keys = np.stack([m.reshape(-1) for m in mesh], axis=1)
    keys[:, 2], keys[:, 5] = np.rint(keys[:, 2]), np.rint(keys[:, 5])
    return keys


def table_fingerprint(params: PusherSliderParams, config: MujocoConfig) -> str:
    """What a table's values depend on: the model parameters, the MuJoCo modelling choices and
    the MuJoCo version (SHA-256, 16 hex characters)."""
    import mujoco

    text = f"{params!r}|{config!r}|mujoco {mujoco.__version__}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class CanonicalTable:
    """The memo of ``g``: ``(K, 6)`` float64 keys ``[p_x, p_y, face, v_n, v_t, c_n]`` and
    ``(K, 6)`` float64 values ``[dx, dy, dtheta, p_x', p_y', face']`` (the MuJoCo next state
    from the canonical pose), looked up by the exact bits of the key.

    Args:
        fingerprint: :func:`table_fingerprint` of the model the values come from.
    """

    def __init__(self, fingerprint: str) -> None:
        self.fingerprint = fingerprint
        self._hash = np.zeros(0, dtype=np.uint64)  # sorted
        self._bits = np.zeros((0, 6), dtype=np.uint64)
        self._keys = np.zeros((0, 6))
        self._vals = np.zeros((0, 6))

    def __len__(self) -> int:
        return self._hash.shape[0]

    def lookup(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``keys (M, 6)`` -> ``(hit (M,) bool, values (M, 6))`` (rows of misses are NaN)."""
        bits = _bits(keys)
        h = _hash(bits)
        vals = np.full((keys.shape[0], 6), np.nan)
        if len(self) == 0:
            return np.zeros(keys.shape[0], dtype=bool), vals
        pos = np.minimum(np.searchsorted(self._hash, h), len(self) - 1)
        hit = (self._hash[pos] == h) & (self._bits[pos] == bits).all(axis=1)
        vals[hit] = self._vals[pos[hit]]
        return hit, vals

    def insert(self, keys: np.ndarray, values: np.ndarray) -> None:
        """Add ``keys (M, 6)`` with ``values (M, 6)`` (keys not already present; a hash
        collision only makes a key miss again, never return another key's value)."""
        if values.shape != keys.shape or not np.isfinite(values).all():
            raise ValueError(f"argument 'values': expected finite ({keys.shape[0]}, 6), got "
                             f"{values.shape}")
        bits = _bits(keys)
        h = np.concatenate([self._hash, _hash(bits)])
        order = np.argsort(h, kind="stable")
        self._hash = h[order]
        self._bits = np.concatenate([self._bits, bits])[order]
        self._keys = np.concatenate([self._keys, keys + 0.0])[order]
        self._vals = np.concatenate([self._vals, values])[order]

    def save(self, path: str | os.PathLike) -> None:
        """Write the table atomically (``torch.save`` of tensors and strings; read back with
        ``weights_only=True``, so loading runs no code)."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        data = {"format": TABLE_FORMAT, "fingerprint": self.fingerprint,
                "keys": torch.from_numpy(self._keys.copy()),
                "values": torch.from_numpy(self._vals.copy())}  # fmt: skip
        atomic_save(data, p)

    @classmethod
    def load(cls, path: str | os.PathLike, fingerprint: str) -> CanonicalTable:
        """Read a table written by :meth:`save`.

        Raises:
            ValueError: not a table file, or values of another model (``fingerprint``).
        """
        try:
            data = torch.load(path, weights_only=True)
            ok = isinstance(data, dict) and data.get("format") == TABLE_FORMAT
        except Exception as exc:  # unreadable or foreign file: say which
            raise ValueError(f"'{path}' is not a MuJoCo transition table: {exc}") from None
        if not ok:
            raise ValueError(f"'{path}' is not a MuJoCo transition table ({TABLE_FORMAT})")
        if data["fingerprint"] != fingerprint:
            raise ValueError(f"'{path}' holds MuJoCo steps of another model or MuJoCo version "
                             f"(fingerprint {data['fingerprint']}, expected {fingerprint})")
        keys, vals = data["keys"].double().numpy(), data["values"].double().numpy()
        if keys.ndim != 2 or keys.shape[1] != 6 or vals.shape != keys.shape:
            raise ValueError(f"'{path}': keys {tuple(keys.shape)} and values "
                             f"{tuple(vals.shape)}, expected two (K, 6) tensors")
        table = cls(fingerprint)
        table.insert(keys, vals)
        return table


@dataclass
class MemoStats:
    """Counters of an :class:`InvariantMujocoStep`: ``queries`` rows asked for, ``unique``
    distinct keys per call (summed over calls), ``hits`` of those found in the table,
    ``misses`` run in MuJoCo, ``sim_seconds`` spent in those runs, ``calls``."""

    calls: int = 0
    queries: int = 0
    unique: int = 0
    hits: int = 0
    misses: int = 0
    sim_seconds: float = 0.0

    @property
    def hit_rate(self) -> float:
        """Fraction of the queried rows served without a MuJoCo run (``nan`` before any)."""
        return 1.0 - self.misses / self.queries if self.queries else math.nan


class InvariantMujocoStep:
    """``step(states (N, 6), actions (N, 3)) -> (N, 6)``: one MuJoCo control step from rest,
    through the memoised canonical step (see the module docstring).

    Args:
        params: the MuJoCo world (geometry, friction, load, ``dt``).
        config: MuJoCo modelling choices.
        executor: where the misses run (a :mod:`ttdp.dp.executors` executor; in-process
            by default).
        chunk_size: points per chunk sent to the executor (default: split evenly).
        table: a memo to start from (e.g. :meth:`CanonicalTable.load`); default empty.

    Attributes:
        table: the :class:`CanonicalTable`; stats: :class:`MemoStats`; inner: the
            :class:`~ttdp.dp.executors.DistributedStep` running :class:`MujocoStep`.
    """

    def __init__(self, params: PusherSliderParams, config: MujocoConfig = DEFAULT_CONFIG,
                 executor: Executor | None = None, *, chunk_size: int | None = None,
                 table: CanonicalTable | None = None) -> None:  # fmt: skip
        self.params, self.config = params, config
        self.inner = DistributedStep(MujocoStep(params, config), executor, chunk_size=chunk_size)
        fp = table_fingerprint(params, config)
        if table is not None and table.fingerprint != fp:
            raise ValueError(f"argument 'table': MuJoCo steps of another model (fingerprint "
                             f"{table.fingerprint}, expected {fp})")
        self.table = table if table is not None else CanonicalTable(fp)
        self.stats = MemoStats()

    def _run(self, keys: np.ndarray) -> np.ndarray:
        """MuJoCo steps from the canonical pose: ``keys (M, 6)`` -> ``(M, 6)`` values."""
        t0 = time.perf_counter()
        k = torch.from_numpy(keys)
        states = torch.cat([torch.zeros(k.shape[0], 3, dtype=k.dtype), k[:, :3]], dim=1)
        out = self.inner(states, k[:, 3:].contiguous()).double().numpy()
        self.stats.sim_seconds += time.perf_counter() - t0
        return out

    def values(self, keys: np.ndarray) -> np.ndarray:
        """``g`` at ``keys (M, 6)``: table hits, the rest run in MuJoCo (and added)."""
        hit, vals = self.table.lookup(keys)
        self.stats.hits += int(hit.sum())
        miss = ~hit
        if miss.any():
            vals[miss] = self._run(keys[miss])
            self.table.insert(keys[miss], vals[miss])
            self.stats.misses += int(miss.sum())
        return vals

    def fill(self, keys: np.ndarray, *, block: int = 8192, path: str | os.PathLike | None = None,
             progress: Callable[[int, int, float], None] | None = None) -> int:  # fmt: skip
        """Compute the missing ones of ``keys (K, 6)`` (e.g. :func:`grid_keys`) in blocks of
        ``block``, saving the table to ``path`` after each (a killed fill resumes from it).

        Returns:
            The number of keys run in MuJoCo. ``progress(done, todo, seconds)`` after each block.
        """
        uniq = np.unique(_bits(keys), axis=0).view(np.float64)
        hit, _ = self.table.lookup(uniq)
        todo = uniq[~hit]
        t0 = time.perf_counter()
        for lo in range(0, todo.shape[0], block):
            part = todo[lo : lo + block]
            self.table.insert(part, self._run(part))
            if path is not None:
                self.table.save(path)
            if progress is not None:
                progress(min(lo + block, todo.shape[0]), todo.shape[0], time.perf_counter() - t0)
        return int(todo.shape[0])

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``(N, 6), (N, 3) -> (N, 6)`` next states ``[m, m, rad, m, m, face]`` (dtype/device
        of ``states``)."""
        if states.ndim != 2 or states.shape[1] != 6:
            raise ValueError(f"argument 'states': expected (N, 6), got {tuple(states.shape)}")
        if actions.ndim != 2 or tuple(actions.shape) != (states.shape[0], 3):
            raise ValueError(f"argument 'actions': expected ({states.shape[0]}, 3), got "
                             f"{tuple(actions.shape)}")
        if not (bool(torch.isfinite(states).all()) and bool(torch.isfinite(actions).all())):
            raise ValueError("arguments 'states', 'actions': expected finite values")
        n = states.shape[0]
        self.stats.calls += 1
        self.stats.queries += n
        if n == 0:
            return states.clone()
        keys = canonical_keys(states, actions)
        bits = _bits(keys)
        h = _hash(bits)
        _, first, inv = np.unique(h, return_index=True, return_inverse=True)
        if not (bits[first][inv] == bits).all():  # a hash collision inside the batch
            _, first, inv = np.unique(bits, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        self.stats.unique += first.shape[0]
        g = torch.from_numpy(self.values(keys[first])[inv])
        s = states.detach().cpu().double()
        c, si = torch.cos(s[:, 2]), torch.sin(s[:, 2])
        out = torch.stack([
            s[:, 0] + c * g[:, 0] - si * g[:, 1],
            s[:, 1] + si * g[:, 0] + c * g[:, 1],
            wrap_angle(s[:, 2] + g[:, 2]),
            g[:, 3], g[:, 4], g[:, 5],
        ], dim=1)  # fmt: skip
        return out.to(device=states.device, dtype=states.dtype)
