"""The package's layering, pinned (parsed with ast: nothing is imported to check it).

Rules, written once here:

1. Packages import downwards only: ``tt <- optim <- dp <- systems <- viz, sim, runtime <- the
   top-level modules`` (``ttdp/cli.py``, ``ttdp/runs.py``, ...). ``sim`` may use ``viz`` (the
   Gymnasium env renders through it); ``runtime`` needs nothing above ``dp``.
2. ``ttdp.tt`` imports only torch and the standard library from outside ttdp.
3. The root's shared helpers (``ttdp._validate``, ``ttdp._io``) and the root itself (the version)
   may be imported from anywhere; they import nothing else from ttdp.
4. A private module (``_name.py``) is private to its package: only modules of that package (and
   its subpackages) import it.
5. A private symbol (``_name``) is private to its module: no other module imports it.
6. No import cycles between ttdp modules (lazy, function-level imports included).
"""

from __future__ import annotations

import ast
import sys
from functools import cache
from pathlib import Path

import ttdp

ROOT = Path(ttdp.__file__).resolve().parent

# package -> the ttdp packages it may import (besides itself and the shared helpers).
BELOW: dict[str, set[str]] = {
    "tt": set(),
    "optim": {"tt"},
    "dp": {"tt", "optim"},
    "systems": {"tt", "optim", "dp"},
    "viz": {"tt", "optim", "dp", "systems"},
    "sim": {"tt", "optim", "dp", "systems", "viz"},
    "runtime": {"tt", "optim", "dp"},
}
SHARED = {"ttdp", "ttdp._validate", "ttdp._io"}
TT_THIRD_PARTY = {"torch"}
# Cycles owned by work in progress elsewhere, each with the way out. Empty the set when fixed:
# test_known_cycles_are_still_there fails once a listed cycle is gone.
KNOWN_CYCLES = {
    # cross.py imports _cross_run lazily, which imports the config/result types from cross.py;
    # moving CrossConfig/CrossInfo/CrossResult/StopReason to their own module ends it.
    frozenset({"ttdp.tt.cross", "ttdp.tt._cross_run"}),
    # runtime.py's PolicyRuntime.load imports export.runtime_from_file lazily, and export.py
    # imports PolicyRuntime; a loader module between them (or load in export.py) ends it.
    frozenset({"ttdp.runtime.export", "ttdp.runtime.runtime"}),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


@cache
def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _imports(path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """(line, absolute module, imported names) of every import in a file (relative resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name, ()) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name, tuple(a.name for a in node.names)))
    return out


def _targets(name: str, names: tuple[str, ...]) -> list[tuple[str, str | None]]:
    """The ttdp modules an import statement loads, with the symbol taken from each (if any):
    ``from ttdp.tt import kernels`` loads the module ``ttdp.tt.kernels``."""
    mods = _modules()
    if not names:
        return [(name, None)]
    out = []
    for n in names:
        sub = f"{name}.{n}"
        out.append((sub, None) if sub in mods else (name, n))
    return out


def _package(module: str) -> str:
    """The layer of a module: its subpackage under ttdp, or ``""`` for top-level modules."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in BELOW) else ""


def _edges() -> list[tuple[str, int, str, str | None]]:
    out = []
    for mod, path in _modules().items():
        for line, name, names in _imports(path):
            if name.split(".")[0] != "ttdp":
                continue
            for target, symbol in _targets(name, names):
                out.append((mod, line, target, symbol))
    return out


def _where(mod: str, line: int) -> str:
    return f"{_modules()[mod].relative_to(ROOT.parent)}:{line}"


def layer_violations() -> list[str]:
    bad = []
    for mod, line, target, _ in _edges():
        if target in SHARED or target.startswith("ttdp._validate.") or mod in SHARED:
            if mod in SHARED and target not in SHARED:
                bad.append(f"{_where(mod, line)}: shared helper {mod} imports {target}")
            continue
        src, dst = _package(mod), _package(target)
        if src == dst or src == "":
            continue
        if dst == "" or dst not in BELOW[src]:
            bad.append(f"{_where(mod, line)}: {mod} ({src or 'top'}) imports {target}")
    return bad


def _is_private_module(module: str) -> str | None:
    """The package a private module belongs to, or None for a public module."""
    parts = module.split(".")
    for k in range(1, len(parts)):
        if parts[k].startswith("_") and not parts[k].startswith("__"):
            return ".".join(parts[:k])
    return None


def privacy_violations() -> list[str]:
    bad = []
    for mod, line, target, symbol in _edges():
        owner = _is_private_module(target)
        if owner is not None and not (mod == owner or mod.startswith(owner + ".")):
            bad.append(f"{_where(mod, line)}: {mod} imports {target}, private to {owner}")
        if symbol and symbol.startswith("_") and not symbol.startswith("__"):
            bad.append(f"{_where(mod, line)}: {mod} imports the private {target}.{symbol}")
    return bad


def cycles() -> set[frozenset[str]]:
    """Strongly connected components (more than one module) of the ttdp import graph."""
    graph: dict[str, set[str]] = {m: set() for m in _modules()}
    for mod, _, target, _ in _edges():
        if target in graph and target != mod:
            graph[mod].add(target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: set[frozenset[str]] = set()

    def visit(v: str) -> None:  # Tarjan; the graph has ~150 nodes, recursion is fine
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_packages_import_downwards_only():
    bad = layer_violations()
    assert not bad, "upward or sideways imports:\n" + "\n".join(bad)


def test_tt_imports_only_torch_and_stdlib():
    bad = []
    for mod, path in _modules().items():
        if _package(mod) != "tt":
            continue
        for line, name, _ in _imports(path):
            top = name.split(".")[0]
            ok = (top == "ttdp" or top in TT_THIRD_PARTY or top in sys.stdlib_module_names
                  or top == "__future__")
            if not ok:
                bad.append(f"{_where(mod, line)}: {name}")
    assert not bad, "ttdp.tt may import only torch and the standard library:\n" + "\n".join(bad)


def test_private_names_stay_private():
    bad = privacy_violations()
    assert not bad, "private modules or symbols used elsewhere:\n" + "\n".join(bad)


def test_no_import_cycles():
    found = cycles()
    new = [sorted(c) for c in found if c not in KNOWN_CYCLES]
    assert not new, f"import cycles: {new}"


def test_known_cycles_are_still_there():
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in cycles()]
    assert not gone, f"these cycles are gone; remove them from KNOWN_CYCLES: {gone}"


def test_the_checks_catch_what_they_should():
    # the rules themselves, on made-up edges
    assert _package("ttdp.tt.grid") == "tt" and _package("ttdp.runs") == ""
    assert _package("ttdp.systems.pusher_slider.task") == "systems"
    assert _is_private_module("ttdp.tt._cross_run") == "ttdp.tt"
    assert _is_private_module("ttdp._validate") == "ttdp"
    assert _is_private_module("ttdp.tt.kernels") is None
    assert "dp" not in BELOW["optim"] and "sim" not in BELOW["systems"]
    mods = _modules()
    assert "ttdp.tt.kernels" in mods and "ttdp.cli" in mods
    assert _targets("ttdp.tt", ("kernels", "TT")) == [("ttdp.tt.kernels", None), ("ttdp.tt", "TT")]
    names = {n for _, n, _ in _imports(ROOT / "tt" / "__init__.py")}
    assert "ttdp.tt.grid" in names and "ttdp.tt.tensor" in names
