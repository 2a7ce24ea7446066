"""The import graph: which way packages import each other (docs/architecture.md's arrows) and,
within each package, a DAG. Every import counts, also one inside a function or under
``TYPE_CHECKING``: a circle hidden that way is still a circle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("lab", "synthetic_mdps", "lmclsvi", "pets", "proofs_check", "paper_figures")
# package -> the packages it must not import (docs/architecture.md, "Packages and the direction
# of imports"): lab imports no side, the two sides import neither each other nor what reads them.
FORBIDDEN = {
    "lab": set(PACKAGES) - {"lab"},
    "synthetic_mdps": {"lmclsvi", "pets", "proofs_check", "paper_figures"},
    "lmclsvi": {"pets", "proofs_check", "paper_figures"},
    "pets": {"synthetic_mdps", "lmclsvi", "proofs_check", "paper_figures"},
}


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules(package: str) -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((ROOT / package).rglob("*.py"))}


def _imports(name: str, path: Path, modules) -> set[str]:
    """The modules of ``modules`` that ``path`` (module ``name``) imports, anywhere in it,
    relative imports resolved: ``import a.b`` names ``a.b``; ``from a import x`` names ``a.x``
    where that is a module, else ``a`` (whose ``__init__`` must then run first)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[:len(package) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            out |= {f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                    for a in node.names}
    return {m for m in out if m in modules and m != name}


def _graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports."""
    modules = _modules(package)
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_within_a_package_form_a_dag(package):
    assert _cycles(_graph(package)) == [], f"import circles in {package}"


def test_the_dag_test_sees_a_circle_behind_type_checking_and_a_function(tmp_path):
    """Negative control: a circle closed only under TYPE_CHECKING, or only inside a function,
    is found."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\nfrom .b import f\n"
                              "if TYPE_CHECKING:\n    from .c import C\n")
    (pkg / "b.py").write_text("def f():\n    from pkg import a\n")
    (pkg / "c.py").write_text("from . import a\n")
    modules = {_module_name(p, tmp_path): p for p in sorted(pkg.rglob("*.py"))}
    graph = {m: _imports(m, p, modules) for m, p in modules.items()}
    assert _cycles(graph) == [["pkg.a", "pkg.b", "pkg.c"]]


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_imports_go_one_way(package):
    """Even a lazy import against the arrows fails."""
    for path in (ROOT / package).rglob("*.py"):
        tree = ast.parse(path.read_text())
        top = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                top |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                top.add(node.module.split(".")[0])
        assert not top & FORBIDDEN[package], path


def test_the_experiment_layer_names_every_module_it_has():
    """``lab``'s docstring is its map: each of its modules is listed there."""
    import lab
    modules = {p.stem for p in (ROOT / "lab").glob("*.py") if p.stem != "__init__"}
    listed = {m for m in modules if f"``{m}``" in lab.__doc__}
    assert listed == modules, sorted(modules - listed)
