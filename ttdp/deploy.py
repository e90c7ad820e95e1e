"""Deploying a trained run: the lean runtime of a run directory, and its export to a file.

:func:`load_runtime` gives the run's feedback law as a :class:`~ttdp.runtime.PolicyRuntime`
(exact argmax over the action grid, the pusher's projection applied as data), which
``ttdp evaluate`` and ``ttdp simulate`` use; :func:`export_run` writes it to a ``.ttdp`` policy
file or an ONNX model.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch

from .runs import RunInfo, load_solution, read_run
from .runtime import EXACT_LIMIT, PolicyRuntime, config_hash, export_onnx, export_solution
from .systems.pusher_slider import projection_spec

__all__ = ["FORMATS", "load_runtime", "export_run"]

FORMATS = ("ttdp", "onnx")
PathLike = str | os.PathLike


def load_runtime(path: PathLike) -> tuple[PolicyRuntime, RunInfo]:
    """The runtime policy of a run directory (from its solution in memory) and the run's info.

    Raises:
        RunError: missing or corrupt run directory or solution.
    """
    run = read_run(path)
    sol = load_solution(run)
    rt = PolicyRuntime.from_solution(sol, projection=projection_spec(run.preset.params))
    return rt, run


def export_run(path: PathLike, out: PathLike, *, fmt: str = "ttdp",
               dtype: torch.dtype | None = None) -> dict:
    """Export the policy of a run directory.

    Args:
        path: the run directory.
        out: target file (``.ttdp`` or ``.onnx``).
        fmt: ``"ttdp"`` (safetensors + JSON policy file) or ``"onnx"``.
        dtype: stored dtype: ``.ttdp`` default as trained, ONNX default ``torch.float32``.

    Returns:
        ``{"path", "format", "bytes", "method", "dtype"}``; ``method`` is what the runtime
        will use (``"exact"``, or ``"ttgo"`` for action grids beyond ``EXACT_LIMIT``).

    Raises:
        RunError: bad run directory. ValueError: unknown format. ImportError: ONNX without
        the ``onnx`` extra.
    """
    if fmt not in FORMATS:
        raise ValueError(f"argument 'fmt': expected one of {FORMATS}, got {fmt!r}")
    run = read_run(path)
    sol = load_solution(run)
    proj = projection_spec(run.preset.params)
    if fmt == "ttdp":
        source = {"system": run.system, "preset": run.preset.name,
                  "params": run.preset.params.to_dict()}
        size = export_solution(sol, out, projection=proj, dtype=dtype, source=source)
        dt = dtype or sol.A.dtype
    else:
        rt = PolicyRuntime.from_solution(sol, projection=proj, method="exact")
        rt.meta.update({"config_hash": config_hash(sol.config), "problem_name":
                        sol.problem.get("name", ""), "problem_fingerprint": sol.fingerprint})
        dt = dtype or torch.float32
        size = export_onnx(rt, out, dtype=dt)
    ns = len(sol.state_order)
    n_actions = math.prod(sol.A.shape[ns:])
    method = "exact" if sol.A.ranks[ns] * n_actions <= EXACT_LIMIT else "ttgo"
    return {"path": str(Path(out)), "format": fmt, "bytes": size, "method": method,
            "dtype": str(dt).replace("torch.", "")}
