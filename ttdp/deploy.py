"""Deploying a trained run of any task: the lean runtime of a run directory, and its export.

:func:`load_runtime` gives the run's feedback law as a :class:`~ttdp.runtime.PolicyRuntime`
(exact argmax over the action grid, the task's projection applied as data, restricted to the
actions its ``Problem.admissible`` allows), which ``ttdp evaluate`` and ``ttdp simulate`` use
for tasks that offer it; :func:`export_run` writes it to a ``.ttdp`` policy file or an ONNX
model, and :func:`load_policy_file` reads such a file back with its domain constraint.

The projection comes from the task (:attr:`~ttdp.systems.Task.runtime_projection`, the
pusher's clamps onto its grid's margin); a task without one gets the projection of its state
grid (clamp each continuous axis to its extent, wrap the periodic ones), checked against the
problem's own ``project`` on seeded states before anything is written.

The domain constraint (``Problem.admissible``: no action whose next state leaves the domain)
needs the task's model, so a file of a task whose problem has ``exits`` holds it as data, under
``"domain"``::

    {"rule": "exits_after_step", "system": TASK, "preset": NAME,
     "config": the run's preset as in run.json, "fingerprint": the problem's}

and :func:`load_policy_file` rebuilds the task's :class:`~ttdp.dp.Problem` from it (checked
against the fingerprint) and enforces its ``admissible``, the rule
``Policy(..., admissible=problem.admissible)`` applies in-process. Files written before this
layout (``"system": "pusher_slider"`` with the model parameters) are still read.
``ttdp.runtime`` alone cannot enforce it (it sits below the systems); ``PolicyRuntime.load``
reports the constraint as declared but not enforced. The ONNX model holds no model either: it
gives the unconstrained argmax (see :mod:`ttdp.runtime.onnx_export`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch

from ._config_json import ConfigJSONError, from_json, to_json
from .dp import Problem
from .runs import RunInfo, load_solution, read_run
from .runtime import (
    EXACT_LIMIT,
    PolicyFileError,
    PolicyRuntime,
    config_hash,
    export_onnx,
    export_solution,
)
from .runtime.projection import check_projection, project_batch
from .systems import get_task

__all__ = ["FORMATS", "load_runtime", "export_run", "load_policy_file", "domain_spec",
           "domain_admissible", "runtime_projection"]

DOMAIN_RULE = "exits_after_step"
_LEGACY_SYSTEM = "pusher_slider"  # the problem name that files of the first layout stored
_N_CHECK = 4096  # seeded states on which a grid projection is checked against the task's

FORMATS = ("ttdp", "onnx")
PathLike = str | os.PathLike


def _grid_projection(problem: Problem) -> list[dict]:
    out: list[dict] = []
    for ax in problem.state_grid.axes:
        if ax.is_discrete:
            out.append({"op": "none"})
        elif ax.period is not None:
            out.append({"op": "wrap", "lo": ax.lo, "period": ax.period})
        else:
            out.append({"op": "clamp", "lo": ax.lo, "hi": ax.hi})
    return out


def _check_projection(spec: list[dict] | None, problem: Problem, task: str) -> None:
    """Raise unless ``spec`` applied as data equals ``problem.project`` on seeded states over
    the grid's extent and as far again beyond each side of it."""
    x = problem.state_grid.random_points(_N_CHECK, torch.Generator().manual_seed(0), beyond=1.0)
    want = problem.projected(x)
    got = project_batch(check_projection(spec, problem.n_state), x)
    if not torch.equal(got, want):
        k = int((got != want).any(dim=0).nonzero()[0])
        raise ValueError(f"task {task!r}: its projection is not the clamp/wrap of its state "
                         f"grid (axis {k}, {problem.state_grid.names[k]!r}, differs); give the "
                         f"task a runtime_projection to deploy it")


def runtime_projection(run: RunInfo) -> list[dict] | None:
    """The run's state projection as data (the format of :mod:`ttdp.runtime.projection`): the
    task's :attr:`~ttdp.systems.Task.runtime_projection`, else that of the state grid, checked
    against the problem's ``project`` (``None``: the problem has no projection).

    Raises:
        ValueError: the task has no ``runtime_projection`` and its ``project`` is not the
            grid's clamp/wrap.
    """
    task = run.task
    if task.runtime_projection is not None:
        return task.runtime_projection(run.preset)
    problem = run.problem()
    if problem.project is None:
        return None
    spec = _grid_projection(problem)
    _check_projection(spec, problem, task.name)
    return spec


def load_runtime(path: PathLike, *, search: str = "auto") -> tuple[PolicyRuntime, RunInfo]:
    """The runtime policy of a run directory (from its solution in memory) and the run's info;
    ``search`` as :class:`~ttdp.runtime.PolicyRuntime`'s.

    Raises:
        RunError: missing or corrupt run directory or solution.
        ValueError: an unknown ``search``.
    """
    run = read_run(path)
    sol = load_solution(run)
    problem = run.problem()
    # the domain constraint needs the model, so it comes from the task, not the file
    rt = PolicyRuntime.from_solution(sol, projection=runtime_projection(run),
                                     admissible=problem.admissible, search=search)
    return rt, run


def domain_spec(run: RunInfo) -> dict | None:
    """The run's domain constraint as JSON data (see the module doc); ``None`` if its problem
    has no ``exits``."""
    problem = run.problem()
    if problem.exits is None:
        return None
    return {"rule": DOMAIN_RULE, "system": run.system, "preset": run.preset_name,
            "config": to_json(run.preset), "fingerprint": problem.fingerprint}


def _legacy_problem(spec: dict, runtime: PolicyRuntime) -> Problem:
    """The pushing problem of a file of the first layout (model parameters only, on the file's
    grids). Imported here, lazily: only such old files name a system's internals."""
    from .systems.pusher_slider.grids import PusherSliderGrids
    from .systems.pusher_slider.params import PusherSliderParams
    from .systems.pusher_slider.task import make_problem

    params = from_json(PusherSliderParams, spec["params"], "domain.params")
    if repr(params) != spec.get("params_repr"):
        raise ValueError("domain parameters do not rebuild to the stored ones")
    grids = PusherSliderGrids("policy-file", runtime.state_grid, runtime.action_grid)
    return make_problem(grids, params)


def domain_admissible(spec: dict, runtime: PolicyRuntime):  # noqa: ANN201
    """``admissible(states (N, d_s), actions (N, d_a)) -> (N,) bool`` of a file's ``"domain"``
    entry: :meth:`ttdp.dp.Problem.admissible` of the task's problem rebuilt from the stored
    configuration.

    Raises:
        ValueError: an unknown rule or task, or a configuration that does not rebuild to the
            stored problem (fingerprint or grids differ).
    """
    if spec.get("rule") != DOMAIN_RULE:
        raise ValueError(f"unknown domain constraint {spec.get('rule')!r}; this ttdp knows "
                         f"{DOMAIN_RULE!r}")
    system = spec.get("system")
    try:
        if system == _LEGACY_SYSTEM:
            problem = _legacy_problem(spec, runtime)
        else:
            try:
                task = get_task(system)
            except ValueError:
                raise ValueError(f"unknown task {system!r} of the domain constraint") from None
            name = spec.get("preset")
            cls = type(task.presets[name] if name in task.presets else task.preset())
            problem = task.make_problem(from_json(cls, spec["config"], "domain.config"))
            if problem.fingerprint != spec.get("fingerprint"):
                raise ValueError("the domain configuration does not rebuild the stored problem "
                                 f"(fingerprint {problem.fingerprint}, stored "
                                 f"{spec.get('fingerprint')})")
    except (KeyError, TypeError, ConfigJSONError) as e:
        raise ValueError(f"domain parameters do not rebuild ({e})") from None
    if (problem.state_grid != runtime.state_grid or problem.action_grid != runtime.action_grid):
        raise ValueError("the domain's problem has other grids than the policy")
    if problem.exits is None:
        raise ValueError(f"task {system!r} has no domain exits to constrain")
    return problem.admissible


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
        RunError: bad run directory. ValueError: unknown format, or a task whose projection
        cannot be written as data. ImportError: ONNX without the ``onnx`` extra.
    """
    if fmt not in FORMATS:
        raise ValueError(f"argument 'fmt': expected one of {FORMATS}, got {fmt!r}")
    run = read_run(path)
    sol = load_solution(run)
    proj = runtime_projection(run)
    if fmt == "ttdp":
        source = {"system": run.system, "preset": run.preset_name,
                  "params": to_json(run.preset.params)}
        size = export_solution(sol, out, projection=proj, dtype=dtype, source=source,
                               domain=domain_spec(run))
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
