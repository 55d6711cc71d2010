"""Each stage in dvc.yaml lists as deps exactly the streetloc modules its script runs.

A module imported by the stage script, directly or through other modules (at module level
or inside a function), changes what the stage computes, so it must be a dep; a listed module
the stage never imports makes DVC re-run it for nothing. The package's ``__init__.py`` runs
for every stage."""

from __future__ import annotations

import pytest
import yaml

from scripts.stage_closure import imported_closure
from tests.conftest import ROOT

STAGES = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]


def stage_body(stage: str) -> dict:
    """A stage's definition; for a ``foreach`` stage, the one its every item is generated from."""
    body = STAGES[stage]
    return body["do"] if "foreach" in body else body


def stage_script(stage: str) -> str:
    return next(word for word in stage_body(stage)["cmd"].split() if word.endswith(".py"))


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
    assert stage_body("localize_variant")["outs"] == ["data/robustness_neighbours/${item}",
                                                      "data/robustness_matches/${item}"]
    assert "data/robustness_neighbours/${item}" in stage_body("track_variant")["deps"]
    assert not [p for p in stage_body("localize_variant")["params"] if p.startswith("track")]
    assert stage_body("track_variant")["params"] == ["track"]
    summary_deps = set(STAGES["robustness_summary"]["deps"])
    assert {"data/robustness_matches", "reports/robustness_tracked"} <= summary_deps
    assert len(variants) == len(set(variants)) > 0


def test_only_the_vote_reads_the_k_of_the_k_nn():
    """The stages that embed, search and register list every ``localize`` key but ``k``; the
    K-NN vote's ``k`` is read by the two stages that vote (and the report, which prints every
    param), so an experiment over K re-runs nothing that searches."""
    from streetloc.config.params import LocalizeParams

    searched = [f"localize.{key}" for key in LocalizeParams.model_fields if key != "k"]
    for stage in ("localize", "localize_variant"):
        assert [p for p in stage_body(stage)["params"] if str(p).startswith("localize")] == searched, stage
    readers = sorted(s for s in STAGES if {"localize", "localize.k"} & set(stage_body(s).get("params", [])))
    assert readers == ["report", "robustness_summary", "vote"]
    assert stage_body("vote")["outs"] == [{"reports/queries": {"cache": False}}]


@pytest.mark.parametrize("params_file", ["params.yaml", "tests/smoke.params.yaml"])
def test_every_param_a_stage_lists_is_in_the_params_file(params_file: str):
    """DVC refuses to run a stage whose listed param key is missing from the file, so the shrunk
    config spells out every key a stage lists, defaults included."""
    data = yaml.safe_load((ROOT / params_file).read_text())
    for stage in STAGES:
        for key in stage_body(stage).get("params", []):
            node = data
            for part in str(key).split("."):
                assert isinstance(node, dict) and part in node, f"{stage}: {key} missing from {params_file}"
                node = node[part]
