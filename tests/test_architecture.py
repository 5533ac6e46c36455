"""The package's imports flow one way (issue 13).

Every ``import`` in ``plan_survey/`` is read with :mod:`ast`, at module level, inside
functions and under ``if TYPE_CHECKING:`` alike (a lazy import is still a dependency), and the
test fails on:

(a) an import circle between modules;
(b) an import from a lower room into a higher one. Rooms, lowest first::

        base      errors, models, progress, version, mavlink.enums (pure constants)
        terrain   terrain/
        mission   mission/
        plan      plan.py            (SurveyPlan: a plain record of what was planned)
        pipeline  pipeline.py        mavlink/ (protocol definitions and the link)
        io, sim   io/ (files, reports, inspect), sim/ (the simulator)
        cli       cli.py and the package facade plan_survey/__init__.py

    A module may import from its own room or from any room of a lower rank. Rooms of one rank
    do not import each other: pipeline and mavlink/ are independent, and io and sim/ are
    siblings (sim takes the MAVLink protocol from mavlink/, never from io/).
    So terrain and mission never import pipeline, io, sim or cli; a record (plan.py) never
    imports io: writing and reporting a plan live in io (``plan_survey.write_plan``,
    ``plan_survey.build_report``), and ``SurveyPlan`` has no methods that reach io.
(c) ``from x import _private`` (a name with one leading underscore) across modules outside the
    tests. A package's private *submodule* (``from . import _som_kernels``,
    ``from ._som_kernels import kernel``) is private to that package and may be imported by
    the modules beside it.

``bench/`` lies outside the package and is not checked here.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "plan_survey"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

#: (module-name prefix, room); the longest matching prefix wins
ROOMS = [
    ("plan_survey.errors", "base"), ("plan_survey.models", "base"),
    ("plan_survey.progress", "base"), ("plan_survey.version", "base"),
    ("plan_survey.mavlink.enums", "base"),
    ("plan_survey.terrain", "terrain"),
    ("plan_survey.mission", "mission"),
    ("plan_survey.plan", "plan"),
    ("plan_survey.pipeline", "pipeline"),
    ("plan_survey.mavlink", "mavlink"),
    ("plan_survey.io", "io"),
    ("plan_survey.sim", "sim"),
    ("plan_survey.cli", "cli"),
    ("plan_survey", "cli"),  # the facade (__init__) re-exports the whole API
]
RANK = {"base": 0, "terrain": 1, "mission": 2, "plan": 3, "pipeline": 4, "mavlink": 4,
        "io": 5, "sim": 5, "cli": 6}


def module_files() -> dict[str, Path]:
    modules = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def room_of(module: str) -> str:
    best = max((prefix for prefix, _ in ROOMS
                if module == prefix or module.startswith(prefix + ".")), key=len)
    return dict(ROOMS)[best]


def imports_of(module: str, path: Path, known: set[str]):
    """(imported module, imported name or None, line) for every import of our package."""
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == PACKAGE or alias.name.startswith(PACKAGE + "."):
                    yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not (source == PACKAGE or source.startswith(PACKAGE + ".")):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                if sub in known:  # ``from pkg import submodule``
                    yield sub, None, node.lineno
                else:
                    yield source, alias.name, node.lineno


def import_graph():
    modules = module_files()
    known = set(modules)
    edges = {}
    for module, path in modules.items():
        for target, name, line in imports_of(module, path, known):
            if target not in known:
                target = target.rpartition(".")[0] if target.rpartition(".")[0] in known \
                    else target
            edges.setdefault(module, []).append((target, name, line))
    return modules, edges


def find_cycles(modules, edges) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), and self-loops."""
    graph = {m: sorted({t for t, _, _ in edges.get(m, []) if t in modules and t != m})
             for m in modules}
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_walker_sees_lazy_and_type_checking_imports(tmp_path):
    """The walker itself, on a made-up module: function-level and TYPE_CHECKING imports count."""
    pkg = tmp_path / PACKAGE / "io"
    pkg.mkdir(parents=True)
    (pkg / "x.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from ..pipeline import SurveyPlan\n"
        "def f():\n    from ..mission import fleet\n    from .y import _hidden\n"
        "import plan_survey.terrain.model\n")
    known = {"plan_survey.pipeline", "plan_survey.mission", "plan_survey.mission.fleet",
             "plan_survey.io.y", "plan_survey.terrain.model"}
    got = {(t, n) for t, n, _ in imports_of("plan_survey.io.x", pkg / "x.py", known)}
    assert got == {("plan_survey.pipeline", "SurveyPlan"), ("plan_survey.mission.fleet", None),
                   ("plan_survey.io.y", "_hidden"), ("plan_survey.terrain.model", None)}
    modules = {"a": None, "b": None, "c": None}
    edges = {"a": [("b", None, 1)], "b": [("c", None, 1)], "c": [("a", None, 1)]}
    assert find_cycles(modules, edges) == [["a", "b", "c"]]
    assert find_cycles(modules, {"a": [("b", None, 1)]}) == []


def test_no_import_circle():
    modules, edges = import_graph()
    cycles = find_cycles(modules, edges)
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_imports_flow_from_lower_rooms_only():
    modules, edges = import_graph()
    bad = []
    for module, targets in edges.items():
        mine = room_of(module)
        for target, _, line in targets:
            theirs = room_of(target)
            if theirs == mine:
                continue
            if RANK[theirs] >= RANK[mine]:
                bad.append(f"{modules[module].relative_to(ROOT.parent)}:{line}: "
                           f"{mine} imports {theirs} ({target})")
    assert not bad, "imports against the flow:\n" + "\n".join(sorted(set(bad)))


def test_no_private_names_imported_across_modules():
    modules, edges = import_graph()
    bad = []
    for module, targets in edges.items():
        for target, name, line in targets:
            if name is None:
                # ``from pkg import _module``: private to its package, fine beside it
                leaf = target.rpartition(".")[2]
                if leaf.startswith("_") and not leaf.startswith("__") \
                        and target.rpartition(".")[0] != module.rpartition(".")[0] \
                        and target.rpartition(".")[0] != module:
                    bad.append(f"{modules[module].relative_to(ROOT.parent)}:{line}: {target}")
                continue
            if name.startswith("_") and not name.startswith("__") and target != module:
                bad.append(f"{modules[module].relative_to(ROOT.parent)}:{line}: "
                           f"from {target} import {name}")
    assert not bad, "private names imported across modules:\n" + "\n".join(sorted(bad))


@pytest.mark.parametrize("room", sorted(RANK))
def test_every_room_is_known(room):
    """Every room named in RANK has at least one module, so the table matches the tree."""
    assert any(room_of(m) == room for m in module_files())


def test_benchmarks_use_public_names_only():
    """bench/ measures the product as a user calls it: no ``from plan_survey... import
    _private`` and no private module of ours imported."""
    bench = ROOT.parent / "bench"
    bad = []
    for path in sorted(bench.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(PACKAGE):
                parts = node.module.split(".") + [a.name for a in node.names]
                bad += [f"{path.name}:{node.lineno} {node.module} {a.name}" for a in node.names
                        if any(p.startswith("_") for p in parts if p != "__future__")
                        and not a.name.startswith("__")]
            elif isinstance(node, ast.Import):
                bad += [f"{path.name}:{node.lineno} {a.name}" for a in node.names
                        if a.name.startswith(PACKAGE)
                        and any(p.startswith("_") for p in a.name.split("."))]
    assert bad == []
