"""The package's layout rules (docs/CONTRACTS.md, "Layout"): imports run one way, and modules
and functions stay small. Read from the source with ``ast``; nothing is imported."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
MAX_PARAMETERS = 12


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] == "plugins":
        parts[0] = "arp_lightning_plugins"
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for folder in ("arp_lightning", "plugins")
           for p in sorted((ROOT / folder).rglob("*.py"))}


def _known(name: str) -> str | None:
    """The module of ours that an imported name lives in (the longest known prefix)."""
    while name not in MODULES:
        if "." not in name:
            return None
        name = name.rsplit(".", 1)[0]
    return name


def imported(module: str) -> set[str]:
    """Every module of ours that ``module`` imports, at its top or inside a function."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1]
            source = ".".join([*base, node.module] if node.module else base) if node.level \
                else node.module
            names = [f"{source}.{alias.name}" for alias in node.names]
        else:
            continue
        found |= {known for name in names if (known := _known(name)) not in (None, module)}
    return found


GRAPH = {module: imported(module) for module in MODULES}


def test_nothing_imports_the_command_module():
    assert [m for m, deps in GRAPH.items() if "arp_lightning.cli" in deps] == []


@pytest.mark.parametrize("layer, forbidden", [
    ("arp_lightning.models", ("arp_lightning.evaluation", "arp_lightning.stages",
                              "arp_lightning.experiments")),
    ("arp_lightning.evaluation", ("arp_lightning.stages", "arp_lightning.experiments")),
    ("arp_lightning.stages", ("arp_lightning.experiments",)),
])
def test_layers_import_downwards(layer, forbidden):
    upward = {m: sorted(d for d in deps if d.startswith(forbidden))
              for m, deps in GRAPH.items() if m.startswith(layer)}
    assert {m: deps for m, deps in upward.items() if deps} == {}


def test_the_store_imports_nothing_above_it():
    allowed = ("arp_lightning.store", "arp_lightning.errors", "arp_lightning.atomic",
               "arp_lightning.fingerprint")
    above = {m: sorted(d for d in deps if not d.startswith(allowed))
             for m, deps in GRAPH.items() if m.startswith("arp_lightning.store")}
    assert {m: deps for m, deps in above.items() if deps} == {}


def test_no_import_cycles():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = stack[stack.index(v):]
            del stack[stack.index(v):]
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in GRAPH:
        if module not in index:
            visit(module)
    assert cycles == []


def test_modules_and_functions_stay_small():
    too_big = defaultdict(list)
    for module, path in MODULES.items():
        if not module.startswith("arp_lightning."):
            continue
        source = path.read_text()
        if source.count("\n") > MAX_MODULE_LINES:
            too_big[module].append(f"{source.count(chr(10))} lines")
        for node in ast.walk(ast.parse(source)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            args = node.args
            params = [*args.posonlyargs, *args.args, *args.kwonlyargs]
            count = len(params) + bool(args.vararg) + bool(args.kwarg)
            count -= bool(params and params[0].arg in ("self", "cls"))
            lines = node.end_lineno - node.lineno + 1
            if lines > MAX_FUNCTION_LINES or count > MAX_PARAMETERS:
                too_big[module].append(f"{node.name}: {lines} lines, {count} parameters")
    assert dict(too_big) == {}
