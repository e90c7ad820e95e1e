"""Dependency direction: ttdp.tt imports only torch, the standard library and ttdp.tt /
ttdp._validate / ttdp._io (parsed with ast, so nothing is imported to check it)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import ttdp

PACKAGE_ROOT = Path(ttdp.__file__).resolve().parent
ALLOWED_TTDP = ("ttdp.tt", "ttdp._validate", "ttdp._io")
ALLOWED_THIRD_PARTY = {"torch"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a file, relative ones resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((node.lineno, name))
    return out


def _allowed(name: str) -> bool:
    top = name.split(".")[0]
    if top == "ttdp":
        return any(name == a or name.startswith(a + ".") for a in ALLOWED_TTDP)
    return top in ALLOWED_THIRD_PARTY or top in sys.stdlib_module_names or top == "__future__"


def _tt_files() -> list[Path]:
    files = sorted((PACKAGE_ROOT / "tt").rglob("*.py")) + [PACKAGE_ROOT / "_io.py"]
    return [f for f in files if f.exists()]


def test_resolver_sees_relative_imports():
    init = PACKAGE_ROOT / "tt" / "__init__.py"
    names = {n for _, n in _imports(init)}
    assert "ttdp.tt.grid" in names and "ttdp.tt.tensor" in names
    evaluate = PACKAGE_ROOT / "tt" / "evaluate.py"
    assert "ttdp._validate" in {n for _, n in _imports(evaluate)}
    assert not _allowed("ttdp.dp.solver") and not _allowed("numpy") and _allowed("torch.linalg")


def test_tt_imports_nothing_else_from_ttdp():
    bad = [
        f"{f.relative_to(PACKAGE_ROOT.parent)}:{line}: {name}"
        for f in _tt_files()
        for line, name in _imports(f)
        if not _allowed(name)
    ]
    assert not bad, "ttdp.tt may import only torch, stdlib, " + ", ".join(ALLOWED_TTDP) + ":\n" + (
        "\n".join(bad)
    )
