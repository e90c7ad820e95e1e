"""The runtime's computation as an ONNX model, for onnxruntime in C++ or a ROS 2 node.

Input ``states`` ``(N, n)`` (natural order), output ``actions`` ``(N, m)`` (natural order) and
``index`` ``(N,)`` (flat action-grid index). The graph is the batch path of
:class:`~ttdp.runtime.PolicyRuntime` written in standard operators (opset 17): the projection
(``Clip``, a ``Mod``-based wrap), the neighbour lookup on arbitrary sorted nodes (a count of
the nodes ``<= x``, since ONNX has no searchsorted; nearest choice on discrete axes), the
interpolated state-side contraction (per axis the one-hot interpolation weights times the row
vector, then one ``MatMul`` with the core), the
precomputed action-side matrix and ``ArgMax``. Needs the ``onnx`` extra (``onnx``; running it
needs ``onnxruntime``).

The graph holds no model of the system, so it gives the unconstrained argmax: a domain
constraint (the pushing task's "no action whose step leaves the block domain", enforced in
Python by ``ttdp.deploy.load_policy_file``) is not in it; the node running it must check its
actions with its own model of the step (writing the pusher's quasi-static step and its contact
modes as ONNX operators is not done).
"""

from __future__ import annotations

import os

import numpy as np
import torch

from .._io import atomic_write_bytes
from ..tt.grid import Axis
from .runtime import PolicyRuntime

__all__ = ["export_onnx", "OPSET"]

OPSET = 17
PathLike = str | os.PathLike


class _Graph:
    """A small builder: constants become initializers, every node gets a fresh output name."""

    def __init__(self, helper, numpy_helper, dtype: np.dtype) -> None:
        self.h, self.nh, self.dtype = helper, numpy_helper, dtype
        self.nodes, self.inits, self._k = [], [], 0

    def name(self, base: str) -> str:
        self._k += 1
        return f"{base}_{self._k}"

    def const(self, value, base: str = "c", dtype=None) -> str:
        arr = np.asarray(value, dtype=dtype if dtype is not None else self.dtype)
        n = self.name(base)
        self.inits.append(self.nh.from_array(arr, n))
        return n

    def op(self, kind: str, *inputs: str, base: str | None = None, **attrs) -> str:
        out = self.name(base or kind.lower())
        self.nodes.append(self.h.make_node(kind, list(inputs), [out], **attrs))
        return out


def _column(g: _Graph, x: str, k: int) -> str:
    return g.op("Gather", x, g.const(k, "col", np.int64), axis=1)


def _remainder(g: _Graph, x: str, lo: float, period: float) -> str:
    """``lo + ((x - lo) mod period)`` with the sign of the divisor (as torch.remainder)."""
    p = g.const(period)
    r = g.op("Mod", g.op("Sub", x, g.const(lo)), p, fmod=1)
    r = g.op("Where", g.op("Less", r, g.const(0.0)), g.op("Add", r, p), r)
    return g.op("Add", r, g.const(lo))


def _project(g: _Graph, x: str, op: str, a: float, b: float) -> str:
    if op == "clamp":
        return g.op("Clip", x, g.const(a), g.const(b))
    if op == "wrap":
        w = _remainder(g, x, a, b)
        top = g.const(a + b)
        w = g.op("Where", g.op("GreaterOrEqual", w, top), g.op("Sub", w, g.const(b)), w)
        inside = g.op("And", g.op("GreaterOrEqual", x, g.const(a)), g.op("Less", x, top))
        return g.op("Where", inside, x, w)
    return x


def _count_le(g: _Graph, x: str, nodes: list[float]) -> str:
    """``(N,)`` int64 number of ``nodes`` that are ``<= x``."""
    if not nodes:
        return g.op("Cast", g.op("Mul", x, g.const(0.0)), to=7)
    ge = g.op("GreaterOrEqual", g.op("Unsqueeze", x, g.const([1], "ax", np.int64)),
              g.const([nodes]))
    return g.op("ReduceSum", g.op("Cast", ge, to=7), g.const([1], "ax", np.int64), keepdims=0)


def _locate(g: _Graph, x: str, axis: Axis) -> tuple[str, str | None, str | None]:
    """``(i0, i1, w)`` names, as :meth:`Axis.locate` (``i1, w`` None on discrete axes)."""
    nodes = [float(v) for v in axis.nodes]
    n = len(nodes)
    if axis.is_discrete:
        d = g.op("Abs", g.op("Sub", g.op("Unsqueeze", x, g.const([1], "ax", np.int64)),
                             g.const([nodes])))
        return g.op("ArgMin", d, axis=1, keepdims=0), None, None
    tab = g.const(nodes, "nodes")
    if axis.periodic:
        xr = _remainder(g, x, nodes[0], float(axis.period))
        i0 = _count_le(g, xr, nodes[1:])
        nxt = g.const(nodes[1:] + [nodes[0] + float(axis.period)], "next")
        i1 = g.op("Gather", g.const([(i + 1) % n for i in range(n)], "pair", np.int64), i0)
    else:
        xr = g.op("Clip", x, g.const(nodes[0]), g.const(nodes[-1]))
        i0 = _count_le(g, xr, nodes[1:-1])
        nxt = g.const(nodes[1:] + [nodes[-1] + 1.0], "next")
        i1 = g.op("Add", i0, g.const(1, "one", np.int64))
    left = g.op("Gather", tab, i0)
    w = g.op("Div", g.op("Sub", xr, left), g.op("Sub", g.op("Gather", nxt, i0), left))
    return i0, i1, g.op("Clip", w, g.const(0.0), g.const(1.0))


def _lerp(g: _Graph, a: str, b: str, w: str) -> str:
    wc = g.op("Unsqueeze", w, g.const([1], "ax", np.int64))
    return g.op("Add", a, g.op("Mul", wc, g.op("Sub", b, a)))


# Per axis, v_new[b] = v[b] @ interpolated slice. Two graphs: gather each state's two slices
# (B, r, 2 r') and one batched MatMul, or the (B, n) one-hot interpolation weights times v as a
# (B, n r) @ (n r, r') GEMM, n / 2 times the multiply-adds. In onnxruntime (1 thread, quick
# policy, 1,000 states) a gathered element cost ~25x a GEMM multiply-add, so the GEMM wins
# below ~50 nodes.
_GEMM_MAX_NODES = 48


def _onehot_mv(g: _Graph, v: str, perm: np.ndarray, i0: str, i1: str | None,
               w: str | None) -> str:
    n, r, rr = perm.shape
    hot = g.const(np.arange(n, dtype=np.int64)[None, :], "range", np.int64)
    et = 1 if g.dtype == np.float32 else 11

    def onehot(i: str) -> str:
        eq = g.op("Equal", g.op("Unsqueeze", i, g.const([1], "ax", np.int64)), hot)
        return g.op("Cast", eq, to=et)

    wts = onehot(i0) if w is None else _lerp(g, onehot(i0), onehot(i1), w)
    z = g.op("Mul", g.op("Unsqueeze", wts, g.const([2], "ax", np.int64)),
             g.op("Unsqueeze", v, g.const([1], "ax", np.int64)))  # (N, n, r)
    z = g.op("Reshape", z, g.const([-1, n * r], "shape", np.int64))
    return g.op("MatMul", z, g.const(perm.reshape(n * r, rr), "core"))


def _gather_mv(g: _Graph, v: str, perm: np.ndarray, i0: str, w: str | None) -> str:
    vv = g.op("Unsqueeze", v, g.const([1], "ax", np.int64))  # (N, 1, r)
    sq = g.const([1], "ax", np.int64)
    if w is None:
        return g.op("Squeeze", g.op("MatMul", vv, g.op("Gather", g.const(perm, "core"), i0)), sq)
    n, _, rr = perm.shape
    # slice i beside its partner i + 1 (0 after the last, used only on periodic axes)
    pair = np.concatenate([perm, perm[[(i + 1) % n for i in range(n)]]], axis=2)
    u = g.op("Squeeze", g.op("MatMul", vv, g.op("Gather", g.const(pair, "pair"), i0)), sq)
    lo = g.op("Slice", u, g.const([0], "s", np.int64), g.const([rr], "s", np.int64), sq)
    hi = g.op("Slice", u, g.const([rr], "s", np.int64), g.const([2 * rr], "s", np.int64), sq)
    return _lerp(g, lo, hi, w)


def export_onnx(runtime: PolicyRuntime, path: PathLike, *,
                dtype: torch.dtype = torch.float32, gemm_max_nodes: int = _GEMM_MAX_NODES) -> int:
    """Write ``runtime``'s exact-enumeration policy as an ONNX model.

    Args:
        runtime: a :class:`PolicyRuntime` with ``method == "exact"``.
        path: target ``.onnx`` file (written atomically).
        dtype: ``torch.float32`` (default) or ``torch.float64`` for the inputs, tables and
            arithmetic.
        gemm_max_nodes: axes with at most this many nodes use the one-hot GEMM graph, longer
            ones the gather graph (same values; a speed trade-off, see above).

    Returns:
        The file size in bytes.

    Raises:
        ImportError: the ``onnx`` package is missing (install ``ttdp[onnx]``).
        ValueError: the runtime does not use exact enumeration, or a bad dtype.
    """
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise ImportError(
            "ONNX export needs the 'onnx' package: pip install 'ttdp[onnx]'"
        ) from None
    if runtime.method != "exact":
        raise ValueError(f"argument 'runtime': ONNX export needs method 'exact', got "
                         f"{runtime.method!r}")
    if dtype not in (torch.float32, torch.float64):
        raise ValueError(f"argument 'dtype': expected torch.float32 or torch.float64, got {dtype}")
    npd = np.float32 if dtype == torch.float32 else np.float64
    et = TensorProto.FLOAT if npd == np.float32 else TensorProto.DOUBLE
    g = _Graph(helper, numpy_helper, np.dtype(npd))
    ns = runtime.n_state
    proj = [_project(g, _column(g, "states", k), *runtime.projection[k]) for k in range(ns)]
    cores = [c.numpy().astype(npd) for c in runtime.cores[:ns]]
    v = None
    for j, axis in enumerate(runtime.state_grid_tt.axes):
        i0, i1, w = _locate(g, proj[runtime.state_order[j]], axis)
        perm = np.ascontiguousarray(cores[j].transpose(1, 0, 2))  # (n, r, r')
        if j == 0:
            rows = g.const(perm[:, 0, :], "core")
            v = g.op("Gather", rows, i0)
            if w is not None:
                v = _lerp(g, v, g.op("Gather", rows, i1), w)
            continue
        if perm.shape[0] <= gemm_max_nodes:
            v = _onehot_mv(g, v, perm, i0, i1, w)
        else:
            v = _gather_mv(g, v, perm, i0, w)
    scores = g.op("MatMul", v, g.const(runtime.action_matrix.numpy().astype(npd), "actions_M"))
    index = g.op("ArgMax", scores, axis=1, keepdims=0)
    acts = g.op("Gather", g.const(runtime.action_table.numpy().astype(npd), "action_table"), index)
    g.nodes.append(helper.make_node("Identity", [acts], ["actions"]))
    g.nodes.append(helper.make_node("Identity", [index], ["index"]))
    graph = helper.make_graph(
        g.nodes, "ttdp_policy",
        [helper.make_tensor_value_info("states", et, ["N", ns])],
        [helper.make_tensor_value_info("actions", et, ["N", runtime.n_action]),
         helper.make_tensor_value_info("index", TensorProto.INT64, ["N"])],
        initializer=g.inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="ttdp")
    model.ir_version = min(model.ir_version, 8)
    meta = runtime.meta
    for k in ("config_hash", "problem_fingerprint", "problem_name"):
        if k in meta:
            helper.set_model_props(model, {**{p.key: p.value for p in model.metadata_props},
                                           k: str(meta[k])})
    onnx.checker.check_model(model)
    data = model.SerializeToString()
    atomic_write_bytes(data, path)
    return len(data)
