"""The per-variant stages' plumbing: the stage's variant argument, a variant recording's
modes file, the sweep's time estimate and the headline figures."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from streetloc.core.io import InputError
from streetloc.core.stage_times import later_stages, record_and_estimate
from streetloc.core.variant_files import VariantRecording
from streetloc.evaluation.tables import HEADLINE_KEYS, headline_metrics
from streetloc.pipeline.robustness_summary import robustness_headline
from tests.conftest import ROOT, params_with


@pytest.mark.parametrize("stage", ["record_variant", "localize_variant", "track_variant"])
@pytest.mark.parametrize("args", [[], ["hail"], ["fog", "rain"]])
def test_a_variant_stage_names_a_bad_variant_and_writes_nothing(tmp_path: Path, stage: str, args: list[str]):
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params_with("localize.k", 5)))
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / f"{stage}.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("params error: robustness.variants: got "), lines
    assert "allowed: one of rain, fog" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]


def test_a_variant_recording_round_trips_its_modes_and_names_a_bad_file(tmp_path: Path):
    rec = VariantRecording(tmp_path / "fog", tmp_path / "modes" / "fog.json")
    with pytest.raises(InputError, match=r"modes/fog.json: missing \(run the record_variant stage first\)"):
        rec.read_modes()
    rec.write_modes(["lidar"], ["oracle"], ["poses"])
    assert rec.read_modes() == {"run": ["lidar"], "from_clear_drive": ["oracle"],
                                "unchanged_recordings": ["poses"]}
    rec.modes_file.write_text("{not json")
    with pytest.raises(InputError, match="fog.json: not JSON"):
        rec.read_modes()
    rec.modes_file.write_text(json.dumps({"run": []}))
    with pytest.raises(InputError, match="expected the keys from_clear_drive, run, unchanged_recordings"):
        rec.read_modes()


def test_the_sweep_estimate_counts_the_stages_dvc_runs_later(tmp_path: Path):
    times = tmp_path / "times.json"
    variants = ("a", "b", "c")
    assert later_stages("record_variant", "c", variants) == (
        [("localize_variant", v) for v in variants] + [("track_variant", v) for v in variants])
    assert later_stages("localize_variant", "c", variants) == [("track_variant", v) for v in variants]
    assert later_stages("track_variant", "c", variants) == []
    assert record_and_estimate("record_variant", "a", 10.0, variants, times) is None  # no localize time yet
    assert record_and_estimate("localize_variant", "a", 4.0, variants, times) is None  # no track time yet
    assert record_and_estimate("track_variant", "a", 2.0, variants, times) == pytest.approx(2 * 2)
    # after record b: record c (unseen: the mean, 15), the three localizations and three trackings
    left = record_and_estimate("record_variant", "b", 20.0, variants, times)
    assert left == pytest.approx(15 + 3 * 4 + 3 * 2)
    assert record_and_estimate("localize_variant", "b", 6.0, variants, times) == pytest.approx(5 + 3 * 2)
    assert record_and_estimate("track_variant", "c", 4.0, variants, times) == 0.0
    assert json.loads(times.read_text())["record_variant"] == {"a": 10.0, "b": 20.0}


def test_headline_metrics_keep_the_headline_modes_and_keys_only():
    row = {k: 0.5 for k in (*HEADLINE_KEYS, "macro_f1", "p95_m")}
    metrics = {"drives": {"lidar": row, "rgbd": row}, "drives_tracked": {"lidar": row},
               "random70": {"lidar": row}}
    head = headline_metrics(metrics)
    assert head == {"drives": {"lidar": {k: 0.5 for k in HEADLINE_KEYS}},
                    "drives_tracked": {"lidar": {k: 0.5 for k in HEADLINE_KEYS}}}


def test_robustness_headline_is_the_worst_and_mean_over_the_variants():
    data = {"clear": {"lidar": {"street_accuracy": 0.0}},
            "fog": {"lidar": {"street_accuracy": 0.5}, "lidar@tracked": {"street_accuracy": 1.0}},
            "rain": {"lidar": {"street_accuracy": 1.0}, "lidar@tracked": {"street_accuracy": 1.0}}}
    assert robustness_headline(data, ("lidar",)) == {
        "lidar": {"worst_street_accuracy": 0.5, "mean_street_accuracy": 0.75},
        "lidar@tracked": {"worst_street_accuracy": 1.0, "mean_street_accuracy": 1.0}}


def test_a_variants_nearest_views_are_read_in_order_and_a_bad_listing_is_named(tmp_path: Path):
    import numpy as np

    from streetloc.core.variant_files import NEIGHBOURS_MODES
    from streetloc.pipeline.track_variant import read_variant_neighbours
    from streetloc.place.localizer import write_neighbours

    queries, maps = np.array([3, 4]), np.array([0, 1, 2])
    with pytest.raises(InputError, match=r"modes.json: missing \(run the localize_variant stage first\)"):
        read_variant_neighbours(tmp_path, queries, maps)
    for mode, view in (("scancontext", 2), ("lidar", 1)):
        write_neighbours(tmp_path / f"{mode}.npz", queries, maps,
                         (np.full((2, 1), view), np.zeros((2, 1), np.float32)))
    (tmp_path / NEIGHBOURS_MODES).write_text(json.dumps(["scancontext", "lidar"]))
    near = read_variant_neighbours(tmp_path, queries, maps)
    assert list(near) == ["scancontext", "lidar"] and near["lidar"][0].tolist() == [[1], [1]]
    with pytest.raises(InputError, match="neighbours do not match the map and query drives"):
        read_variant_neighbours(tmp_path, np.array([3, 5]), maps)
    (tmp_path / NEIGHBOURS_MODES).write_text("[not json")
    with pytest.raises(InputError, match="modes.json: not JSON"):
        read_variant_neighbours(tmp_path, queries, maps)
    (tmp_path / NEIGHBOURS_MODES).write_text(json.dumps({"lidar": 1}))
    with pytest.raises(InputError, match="expected a list of mode names"):
        read_variant_neighbours(tmp_path, queries, maps)
