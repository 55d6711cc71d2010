"""The modules of ``streetloc`` import each other without a cycle.

A cycle works until someone imports its modules in another order (a worker
process, a test, a benchmark) and then fails with a half-initialised module;
imports inside functions count, since they run the first time the function
does. Only the source is read (``ast``), nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "streetloc"


def _module_name(path: Path, package: Path) -> str:
    parts = (package.name, *path.relative_to(package).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


class _Imports(ast.NodeVisitor):
    """The package-internal modules one module imports, at any depth of its code."""

    def __init__(self, module: str, is_package: bool, modules: set[str]) -> None:
        self.module, self.is_package, self.modules = module, is_package, modules
        self.found: set[str] = set()

    def _add(self, name: str) -> None:
        if name.split(".")[0] == self.module.split(".")[0]:
            self.found.add(name)

    def visit_If(self, node: ast.If) -> None:
        # `if TYPE_CHECKING:` imports never run; they cannot close a cycle.
        test = node.test
        if getattr(test, "id", getattr(test, "attr", None)) == "TYPE_CHECKING":
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = node.module or ""
        if node.level:  # relative: from the module's package, one level up per extra dot
            anchor = self.module.split(".")
            anchor = anchor[:len(anchor) - node.level + (1 if self.is_package else 0)]
            base = ".".join(anchor + ([base] if base else []))
        for alias in node.names:  # `from pkg import mod` imports the submodule pkg.mod
            sub = f"{base}.{alias.name}"
            self._add(sub if sub in self.modules else base)


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Module name -> the package's modules it imports (module-level or inside functions)."""
    paths = {_module_name(p, package): p for p in sorted(package.rglob("*.py"))}
    graph = {}
    for name, path in paths.items():
        visitor = _Imports(name, path.name == "__init__.py", set(paths))
        visitor.visit(ast.parse(path.read_text(), filename=str(path)))
        graph[name] = {m for m in visitor.found if m in paths and m != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as the list of its modules, first one repeated at the end; None when there is none."""
    done: set[str] = set()
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        if node in stack:
            return stack[stack.index(node):] + [node]
        if node in done:
            return None
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if cycle := visit(dep):
                return cycle
        stack.pop()
        done.add(node)
        return None

    for node in sorted(graph):
        if cycle := visit(node):
            return cycle
    return None


def test_the_cycle_finder_names_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_module_and_function_level_imports(tmp_path: Path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.b import f\n")
    (pkg / "b.py").write_text("def f():\n    from pkg import a\n    import pkg.c\n    from . import d\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import a\n")
    (pkg / "d.py").write_text("")
    graph = import_graph(pkg)
    assert graph == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a", "pkg.c", "pkg.d"},
                     "pkg.c": set(), "pkg.d": set()}
    assert find_cycle(graph) == ["pkg.a", "pkg.b", "pkg.a"]


def test_streetloc_has_no_import_cycle():
    graph = import_graph()
    assert "streetloc.config.params" in graph and graph["streetloc.pipeline.localize_variant"]  # read
    cycle = find_cycle(graph)
    assert cycle is None, f"import cycle: {' -> '.join(cycle)}"


def test_params_imports_only_light_modules():
    """The schema is imported by nearly every module: it must not pull in the pipeline."""
    graph, seen, todo = import_graph(), set(), ["streetloc.config.params"]
    while todo:
        for dep in graph[todo.pop()] - seen:
            seen.add(dep)
            todo.append(dep)
    # conditions' sensor models: pure numpy, no simulation, images or torch
    assert seen <= {"streetloc.config.conditions", "streetloc.config.variants", "streetloc.exact.exactmath",
                    "streetloc.sensor_models.intensity", "streetloc.sensor_models.weather"}, seen


def test_no_module_imports_a_stage_module():
    """Stage modules (``streetloc.pipeline.*``) sit on top: the library below them and the
    other stages never import one, so a stage's ``deps`` hold only what it uses."""
    graph = import_graph()
    stages = {m for m in graph if m.startswith("streetloc.pipeline.")}
    assert "streetloc.pipeline.localize" in stages
    offenders = {m: sorted(graph[m] & stages) for m in graph if graph[m] & stages}
    assert offenders == {}, offenders


def test_stage_modules_are_named_as_the_dvc_stages():
    import yaml

    stages = yaml.safe_load((PACKAGE.parent / "dvc.yaml").read_text())["stages"]
    modules = {p.stem for p in (PACKAGE / "pipeline").glob("*.py")} - {"__init__"}
    assert modules == set(stages)
