"""Deploying a trained run: the lean runtime of a run directory, and its export to a file.

:func:`load_runtime` gives the run's feedback law as a :class:`~ttdp.runtime.PolicyRuntime`
(exact argmax over the action grid, the pusher's projection applied as data, restricted to
actions that keep the block in the domain), which
``ttdp evaluate`` and ``ttdp simulate`` use; :func:`export_run` writes it to a ``.ttdp`` policy
file or an ONNX model, and :func:`load_policy_file` reads such a file back with its domain
constraint.

The domain constraint (``Problem.admissible``: no action whose next state leaves the block
domain) needs the pushing model, so the file holds it as data, under ``"domain"``::

    {"rule": "exits_after_step", "system": "pusher_slider",
     "params": PusherSliderParams.to_dict(), "params_repr": repr(params)}

and :func:`load_policy_file` rebuilds the task's :class:`~ttdp.dp.Problem` from it (the model
of ``ttdp.systems.pusher_slider`` with those parameters, on the file's grids) and enforces its
``admissible``, the rule ``Policy(..., admissible=problem.admissible)`` applies in-process.
``ttdp.runtime`` alone cannot (it sits below the systems); ``PolicyRuntime.load`` reports the
constraint as declared but not enforced. The ONNX model holds no model either: it gives the
unconstrained argmax (see :mod:`ttdp.runtime.onnx_export`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any

import torch

from .runs import RunInfo, load_solution, read_run
from .runtime import (
    EXACT_LIMIT,
    PolicyFileError,
    PolicyRuntime,
    config_hash,
    export_onnx,
    export_solution,
)
from .systems.pusher_slider import projection_spec
from .systems.pusher_slider.grids import PusherSliderGrids
from .systems.pusher_slider.params import PusherSliderParams, RewardConfig
from .systems.pusher_slider.task import grid_params, make_problem

__all__ = ["FORMATS", "load_runtime", "export_run", "load_policy_file", "domain_spec",
           "domain_admissible"]

DOMAIN_RULE = "exits_after_step"
DOMAIN_SYSTEM = "pusher_slider"

FORMATS = ("ttdp", "onnx")
PathLike = str | os.PathLike


def load_runtime(path: PathLike) -> tuple[PolicyRuntime, RunInfo]:
    """The runtime policy of a run directory (from its solution in memory) and the run's info.

    Raises:
        RunError: missing or corrupt run directory or solution.
    """
    run = read_run(path)
    sol = load_solution(run)
    problem = run.preset.problem()
    # the domain constraint needs the model, so it comes from the task, not the file
    rt = PolicyRuntime.from_solution(sol, projection=_projection(run),
                                     admissible=problem.admissible)
    return rt, run


def domain_spec(params: PusherSliderParams) -> dict:
    """The pushing task's domain constraint as JSON data (see the module doc)."""
    return {"rule": DOMAIN_RULE, "system": DOMAIN_SYSTEM, "params": params.to_dict(),
            "params_repr": repr(params)}


def _tuples(v: Any) -> Any:
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def _params_from_dict(d: dict) -> PusherSliderParams:
    kw = {f.name: _tuples(d[f.name]) for f in dataclasses.fields(PusherSliderParams)
          if f.init and f.name in d and f.name != "reward"}
    if isinstance(d.get("reward"), dict):
        kw["reward"] = RewardConfig(**{k: _tuples(v) for k, v in d["reward"].items()})
    return PusherSliderParams(**kw)


def domain_admissible(spec: dict, runtime: PolicyRuntime):  # noqa: ANN201
    """``admissible(states (N, 6), actions (N, 3)) -> (N,) bool`` of a file's ``"domain"``
    entry: :meth:`ttdp.dp.Problem.admissible` of the pushing problem rebuilt from the stored
    parameters on the runtime's grids.

    Raises:
        ValueError: an unknown rule or system, or parameters that do not rebuild to the
            stored ones (``repr`` differs).
    """
    if spec.get("rule") != DOMAIN_RULE or spec.get("system") != DOMAIN_SYSTEM:
        raise ValueError(f"unknown domain constraint {spec.get('rule')!r} of system "
                         f"{spec.get('system')!r}; this ttdp knows {DOMAIN_RULE!r} of "
                         f"{DOMAIN_SYSTEM!r}")
    try:
        params = _params_from_dict(spec["params"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"domain parameters do not rebuild ({e})") from None
    if repr(params) != spec.get("params_repr"):
        raise ValueError("domain parameters do not rebuild to the stored ones")
    grids = PusherSliderGrids("policy-file", runtime.state_grid, runtime.action_grid)
    return make_problem(grids, params).admissible


def load_policy_file(path: PathLike, *, method: str = "auto") -> PolicyRuntime:
    """A ``.ttdp`` policy file as a runtime that enforces the file's domain constraint.

    Equals ``Policy(solution, ttgo=EXACT, project=..., admissible=problem.admissible)`` of
    the exported run (exact method). A file without a ``"domain"`` entry acts unconstrained,
    as :meth:`PolicyRuntime.load`.

    Raises:
        PolicyFileError: (one line) missing, corrupt or foreign file, or a domain entry that
            this version cannot rebuild.
    """
    rt = PolicyRuntime.load(path, method=method)
    if rt.domain is not None:
        try:
            rt.admissible = domain_admissible(rt.domain, rt)
        except ValueError as e:
            msg = str(e).splitlines()[0]
            raise PolicyFileError(f"'{os.fspath(path)}' is not a valid ttdp policy file: "
                                  f"{msg}") from None
    return rt


def _projection(run: RunInfo) -> list[dict]:
    """The task's projection as data: onto the extent of the training grid (its margin)."""
    return projection_spec(grid_params(run.preset.grids, run.preset.params))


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
    proj = _projection(run)
    if fmt == "ttdp":
        source = {"system": run.system, "preset": run.preset.name,
                  "params": run.preset.params.to_dict()}
        size = export_solution(sol, out, projection=proj, dtype=dtype, source=source,
                               domain=domain_spec(run.preset.params))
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
