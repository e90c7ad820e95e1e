"""ttdp.runtime sits above ttdp.dp: it imports only ttdp.tt, ttdp.optim, ttdp.dp and the shared
helpers (parsed with ast, nothing imported), plus torch, numpy and, for ONNX export, onnx."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import ttdp

ROOT = Path(ttdp.__file__).resolve().parent
ALLOWED = ("ttdp.tt", "ttdp.optim", "ttdp.dp", "ttdp._validate", "ttdp._io")
THIRD_PARTY = {"torch", "numpy", "onnx"}


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # files of ttdp/runtime: level 1 is ttdp.runtime, 2 is ttdp
                base = ["ttdp", "runtime"][: 3 - node.level]
                out.append((node.lineno, ".".join(base + ([node.module] if node.module else []))))
            else:
                out.append((node.lineno, node.module or ""))
    return out


def _ok(name: str) -> bool:
    top = name.split(".")[0]
    if top == "ttdp":
        return name in ("ttdp", "ttdp.runtime") or name.startswith("ttdp.runtime.") or any(
            name == a or name.startswith(a + ".") for a in ALLOWED)
    return top in THIRD_PARTY or top in sys.stdlib_module_names or top == "__future__"


def test_runtime_imports_stay_below_it():
    files = sorted((ROOT / "runtime").glob("*.py"))
    assert len(files) >= 5
    bad = [f"{f.name}:{line} imports {name}" for f in files for line, name in _imports(f)
           if not _ok(name)]
    assert not bad, bad


def test_the_checker_catches_an_upward_import():
    assert not _ok("ttdp.systems.pusher_slider") and not _ok("ttdp.sim") and _ok("ttdp.tt.grid")
