"""Each stage in dvc.yaml lists as deps exactly the streetloc modules its script runs.

A module imported by the stage script, directly or through other modules (at module level
or inside a function), changes what the stage computes, so it must be a dep; a listed module
the stage never imports makes DVC re-run it for nothing. The package's ``__init__.py`` runs
for every stage."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

STAGES = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def stage_body(stage: str) -> dict:
    """A stage's definition; for a ``foreach`` stage, the one its every item is generated from."""
    body = STAGES[stage]
    return body["do"] if "foreach" in body else body


def stage_script(stage: str) -> str:
    return next(word for word in stage_body(stage)["cmd"].split() if word.endswith(".py"))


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
    seen, todo = {"streetloc/__init__.py"}, [script]
    while todo:
        for module in _imports(ROOT / todo.pop()) - seen:
            seen.add(module)
            todo.append(module)
    return seen


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_stage_deps_are_the_modules_its_script_imports(stage: str):
    body, script = stage_body(stage), stage_script(stage)
    listed = {d for d in body["deps"] if isinstance(d, str) and d.startswith("streetloc/")}
    needed = imported_closure(script)
    assert sorted(needed - listed) == [], f"{stage}: imported but not in deps"
    assert sorted(listed - needed) == [], f"{stage}: in deps but never imported"
    assert script in body["deps"]


def test_generated_stages_are_three_per_variant():
    """``dvc.yaml``'s per-variant stages expand over ``robustness.variants`` of params.yaml, each
    variant's own outputs and inputs named by the variant."""
    variants = yaml.safe_load((ROOT / "params.yaml").read_text())["robustness"]["variants"]
    for stage in ("record_variant", "localize_variant", "track_variant"):
        assert STAGES[stage]["foreach"] == "${robustness.variants}"
        assert stage_body(stage)["cmd"].endswith(" ${item}")
    assert stage_body("record_variant")["outs"][0] == "data/robustness/${item}"
    assert "data/robustness/${item}" in stage_body("localize_variant")["deps"]
    # The tracking reads the single-frame stage's nearest views, never its params or tables.
    assert stage_body("localize_variant")["outs"][0] == "data/robustness_neighbours/${item}"
    assert "data/robustness_neighbours/${item}" in stage_body("track_variant")["deps"]
    assert "track" not in stage_body("localize_variant")["params"]
    assert stage_body("track_variant")["params"] == ["track"]
    assert {"reports/robustness", "reports/robustness_tracked"} <= set(STAGES["robustness_summary"]["deps"])
    assert len(variants) == len(set(variants)) > 0
