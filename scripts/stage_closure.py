"""The streetloc modules a stage script runs: the files it imports, directly or through other
modules (at module level or inside a function), and the ``__init__.py`` of every package above
them. ``dvc.yaml`` and ``scale/dvc.yaml`` list exactly these as each stage's code deps
(tests/test_dvc_deps.py checks both; scripts/write_scale_dvc.py writes the study's)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module_files(name: str) -> set[str]:
    """The files importing dotted ``name`` runs: the module (or package ``__init__``) and the
    ``__init__.py`` of every package above it."""
    parts = name.split(".")
    out = {"/".join(parts[:i]) + "/__init__.py" for i in range(1, len(parts))}
    leaf = "/".join(parts)
    for candidate in (f"{leaf}.py", f"{leaf}/__init__.py"):
        if (ROOT / candidate).is_file():
            return out | {candidate}
    return set()


def _imports(path: Path) -> set[str]:
    """The streetloc modules a file imports anywhere in it, as repo-relative paths."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "streetloc":
            # `from pkg import mod` imports the submodule pkg.mod; `from mod import name`, mod
            names = [f"{node.module}.{a.name}" if _module_files(f"{node.module}.{a.name}") else node.module
                     for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.split(".")[0] == "streetloc"]
        for n in names:
            out |= _module_files(n)
    return out


def imported_closure(script: str) -> set[str]:
    """Repo-relative paths of every streetloc file the script ``script`` (repo-relative) runs."""
    seen, todo = {"streetloc/__init__.py"}, [script]
    while todo:
        for module in _imports(ROOT / todo.pop()) - seen:
            seen.add(module)
            todo.append(module)
    return seen
