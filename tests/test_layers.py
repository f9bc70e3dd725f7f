"""The layering of docs/architecture.md, checked on the source: each module imports only from
its own layer or the layers above it, and the analysis layer never reaches the solver."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "vesiflow"
#: layer of each subpackage (top-level modules: grid and _checks at 1, cli at 6)
LAYER = {"grid": 1, "_checks": 1, "numerics": 2, "model": 3, "runs": 4, "analysis": 5, "cli": 6}
#: the solver: what analysis must not import, directly or through the modules it imports
SOLVER = {"vesiflow.numerics.fluid", "vesiflow.numerics.transport", "vesiflow.model.stepping",
          "vesiflow.runs.simulate"}
#: known exceptions, each with its reason (docs/architecture.md, "Where things are now")
ALLOWED = {
    # the branch table is written with the project's atomic netCDF writer and provenance,
    # imported lazily inside the three functions that use it (tabulate_branches, write_table, main)
    ("vesiflow.model.reference", "vesiflow.runs.io"),
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


def _imports(path: Path) -> set[str]:
    """The vesiflow modules a file imports, at any depth (function-level imports included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("vesiflow")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("vesiflow"):
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists() else node.module)
    return found


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
# (the package's own __init__ only re-exports the API; ``from vesiflow import __version__`` is no
# dependency on what it re-exports)
GRAPH = {name: {m for m in _imports(p) if m in MODULES and m != "vesiflow"} for name, p in MODULES.items()}


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYER.get(parts[1]) if len(parts) > 1 else None


def test_the_package_has_one_subpackage_per_layer():
    assert {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()} == {
        "numerics", "model", "runs", "analysis"}
    flat = {p.stem for p in PACKAGE.glob("*.py")}
    assert flat == {"__init__", "grid", "_checks", "cli"}


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) is not None))
def test_imports_come_from_the_same_layer_or_above(module):
    layer = _layer(module)
    for dep in GRAPH[module]:
        if _layer(dep) is None or (module, dep) in ALLOWED:
            continue
        assert _layer(dep) <= layer, f"{module} (layer {layer}) imports {dep} (layer {_layer(dep)})"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("vesiflow.analysis")))
def test_analysis_never_reaches_the_solver(module):
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        for dep in GRAPH[m] - seen:
            seen.add(dep)
            todo.append(dep)
    reached = seen & SOLVER
    assert not reached, f"{module} reaches the solver through {sorted(reached)}"
