"""Deployable policies: a ``.ttdp`` file (safetensors + JSON, no pickle) and a lean runtime.

``export_solution(solution, "policy.ttdp", projection=...)`` writes the file;
``PolicyRuntime.load("policy.ttdp").act(state)`` acts: exact argmax of the advantage TT over the
whole action grid, with the action-side contraction precomputed on load (see
:mod:`ttdp.runtime.runtime`; exact enumeration or TTGO is picked by the cost model of
:mod:`ttdp.runtime.cost`, and on large action grids the one-state path may use the exact pruned
search of :mod:`ttdp.runtime._prune`). A domain constraint the file declares needs the system's
model: ``ttdp.deploy.load_policy_file`` rebuilds and enforces it. ``export_onnx`` writes the same
computation as an ONNX model (the unconstrained argmax).
Sits above :mod:`ttdp.dp`; imports only :mod:`ttdp.tt`, :mod:`ttdp.optim` and :mod:`ttdp.dp`.
"""

from .export import config_hash, export_solution, runtime_from_file
from .fileformat import FORMAT, VERSION, PolicyFileError, read_policy_file
from .runtime import EXACT_LIMIT, PolicyRuntime

__all__ = [
    "PolicyRuntime",
    "PolicyFileError",
    "export_solution",
    "runtime_from_file",
    "read_policy_file",
    "config_hash",
    "export_onnx",
    "EXACT_LIMIT",
    "FORMAT",
    "VERSION",
]


def export_onnx(runtime: PolicyRuntime, path, **kwargs):  # noqa: ANN001, ANN201
    """Write ``runtime``'s computation as an ONNX model (needs the ``onnx`` extra); see
    :func:`ttdp.runtime.onnx_export.export_onnx`."""
    from .onnx_export import export_onnx as _export

    return _export(runtime, path, **kwargs)
