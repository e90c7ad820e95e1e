"""Export a solution to a ``.ttdp`` policy file, and build a runtime from one.

The file holds what acting needs and nothing else: the advantage TT's cores, the state and
action grids (natural order) with the TT variable orders, the state projection, the TTGO
settings (used only by the fallback method), optionally the problem's domain constraint as
data (``"domain"``, see :func:`export_solution`) and, for provenance, a SHA-256 of the training
configuration, the problem's fingerprint, iterations and stop reason.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from typing import Any

import torch

from .. import __version__
from ..tt.grid import Grid
from .fileformat import PolicyFileError, read_policy_file, write_policy_file
from .projection import check_projection, projection_to_json
from .runtime import PolicyRuntime

__all__ = ["export_solution", "runtime_from_file", "config_hash"]

PathLike = str | os.PathLike


def config_hash(config: Any) -> str:
    """SHA-256 (hex) of a :class:`ttdp.dp.SolverConfig` as canonical JSON."""
    text = json.dumps(config.to_dict(), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def export_solution(solution: Any, path: PathLike, *, projection: Any = None,
                    dtype: torch.dtype | None = None, source: dict | None = None,
                    domain: dict | None = None) -> int:
    """Write the policy of a :class:`ttdp.dp.Solution` to ``path`` (atomically).

    Args:
        solution: the solution (its advantage TT ``A`` and problem identity are used).
        path: target file, conventionally ``*.ttdp``.
        projection: the state projection as data (see :mod:`ttdp.runtime.projection`);
            ``None``: none.
        dtype: store the cores as ``torch.float64`` or ``torch.float32`` (default: as trained).
        source: extra JSON-able provenance (e.g. the preset name).
        domain: the domain constraint as JSON-able data, for a loader that can rebuild it
            (``ttdp.deploy.load_policy_file`` for the pushing task: the system's name and
            model parameters). The runtime alone cannot evaluate it (it needs the model); it
            records it (:attr:`PolicyRuntime.domain`) and says whether it is enforced.

    Returns:
        The file size in bytes.
    """
    ns = len(solution.state_order)
    proj = check_projection(projection, ns)
    dtype = dtype or solution.A.dtype
    if dtype not in (torch.float64, torch.float32):
        raise ValueError(f"argument 'dtype': expected torch.float64 or torch.float32, got {dtype}")
    cfg = solution.config
    meta = {
        "ttdp_version": __version__,
        "state_grid": solution.problem["state_grid"],
        "action_grid": solution.problem["action_grid"],
        "state_order": list(solution.state_order),
        "action_order": list(solution.action_order),
        "projection": projection_to_json(proj),
        "ttgo": json.loads(json.dumps(dataclasses.asdict(cfg.ttgo))),
        "config_hash": config_hash(cfg),
        "problem_name": solution.problem.get("name", ""),
        "problem_fingerprint": solution.fingerprint,
        "iterations": int(solution.iterations),
        "stop_reason": getattr(solution.stop_reason, "value", str(solution.stop_reason)),
        "ranks": list(solution.A.ranks),
        "dtype": str(dtype).replace("torch.", ""),
        "source": dict(source or {}),
    }
    if domain is not None:
        if not isinstance(domain, dict):
            raise TypeError(f"argument 'domain': expected a dict or None, got "
                            f"{type(domain).__name__}")
        meta["domain"] = json.loads(json.dumps(domain))
    tensors = {f"core.{k}": c.to(dtype) for k, c in enumerate(solution.A.cores)}
    return write_policy_file(path, meta, tensors)


def runtime_from_file(path: PathLike, *, method: str = "auto", admissible: Any = None,
                      search: str = "auto") -> PolicyRuntime:
    """A :class:`PolicyRuntime` from a policy file (no solver, no pickle).

    ``admissible``: the domain constraint to enforce (see :class:`PolicyRuntime`); a file's
    ``"domain"`` entry is data for a loader that can rebuild it (``ttdp.deploy``).
    ``search``: the one-state search (see :class:`PolicyRuntime`).

    Raises:
        PolicyFileError: (one line) missing, corrupt, foreign or inconsistent file.
    """
    if method not in ("auto", "exact", "ttgo"):
        raise ValueError(f"argument 'method': expected 'auto', 'exact' or 'ttgo', got {method!r}")
    pf = read_policy_file(path)
    m = pf.meta
    try:
        sg, ag = Grid.from_dict(m["state_grid"]), Grid.from_dict(m["action_grid"])
        d = sg.d + ag.d
        cores = [pf.tensors[f"core.{k}"] for k in range(d)]
        if len(pf.tensors) != d:
            raise ValueError(f"{len(pf.tensors)} tensors for {d} cores")
        ttgo = None
        if isinstance(m.get("ttgo"), dict):
            from ..optim import TTGOConfig

            names = {f.name for f in dataclasses.fields(TTGOConfig)}
            ttgo = TTGOConfig(**{k: v for k, v in m["ttgo"].items() if k in names})
        return PolicyRuntime(cores, sg, ag, tuple(m["state_order"]), tuple(m["action_order"]),
                             projection=m.get("projection"), meta=m, method=method, ttgo=ttgo,
                             admissible=admissible, search=search)
    except (KeyError, ValueError, TypeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise PolicyFileError(f"'{os.fspath(path)}' is not a valid ttdp policy file: "
                              f"inconsistent content ({msg})") from None
