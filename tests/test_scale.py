"""The city-size study (``scale/dvc.yaml``): its params, each city's params, the figures it
gathers, the measuring wrapper, and the whole study on the smoke city in a temporary clone,
whose every output must equal the pipeline's own on the same params."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from streetloc.config.params import ParamsError, load_params, params_from_dict, params_to_dict
from streetloc.scale.cities import LEAN_MICRO_BATCH, city_params
from streetloc.scale.collect import city_figures, database_rows
from streetloc.scale.config import scale_params_from_dict
from streetloc.scale.measure import measure_command
from streetloc.scale.summary import plot_study, read_cities, study_document, study_markdown
from tests.conftest import ROOT, SMOKE_PARAMS, SmokeRun, run_ok, smoke_clone

SMOKE_CITY = {"streets": 2, "size_m": 40.0}  # the smoke params' own city (tests/smoke.params.yaml)


def _smoke() -> dict:
    return yaml.safe_load(SMOKE_PARAMS.read_text())


def test_the_committed_study_pipeline_is_the_one_written_from_dvc_yaml():
    """scale/dvc.yaml is scripts/write_scale_dvc.py's output: each city runs the pipeline's own
    stages with their deps, params and outputs, so a change to dvc.yaml reaches the study."""
    proc = subprocess.run([sys.executable, "scripts/write_scale_dvc.py", "--check"], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    study = yaml.safe_load((ROOT / "scale" / "dvc.yaml").read_text())["stages"]
    pipeline = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    for name in ("simulate", "images", "train", "train_retrieval", "localize", "vote", "track", "evaluate"):
        do = study[name]["do"]
        assert do["wdir"] == "cities/${key}"
        assert do["cmd"].endswith(f"-- python ../../../stages/{name}.py")
        code = sorted(d for d in pipeline[name]["deps"] if d.startswith(("stages/", "streetloc/")))
        assert sorted(d.removeprefix("../../../") for d in do["deps"] if d.startswith("../../../")) == code
        assert do["params"] == pipeline[name].get("params", [])


def test_the_study_params_are_validated_with_one_line_naming_the_key():
    good = {"cities": {"c4": SMOKE_CITY}}
    assert scale_params_from_dict(good).spacing_m == 2.0
    cases = [({**good, "spacing": 2.0}, "spacing: unknown key"),
             ({**good, "memory": "small"}, "memory:"),
             ({**good, "spacing_m": 0}, "spacing_m:"),
             ({"cities": {}}, "cities:"),
             ({"cities": {"City 4": SMOKE_CITY}}, "cities.City 4:"),
             ({"cities": {"c4": {"streets": 4}}}, "cities.c4.size_m:"),
             ({"cities": {"c4": {**SMOKE_CITY, "lanes": 2}}}, "cities.c4.lanes: unknown key")]
    for data, start in cases:
        with pytest.raises(ParamsError) as err:
            scale_params_from_dict(data)
        assert str(err.value).startswith(start), (data, str(err.value))
        assert "\n" not in str(err.value)


def test_a_city_is_the_base_params_with_its_size():
    p = scale_params_from_dict({"memory": "base", "spacing_m": 2.0, "cities": {"smoke": SMOKE_CITY}})
    # The smoke city at the smoke spacing: the smoke params themselves, every key.
    assert city_params(_smoke(), p.cities["smoke"], p) == params_to_dict(load_params(SMOKE_PARAMS))
    lean = scale_params_from_dict({"spacing_m": 1.0, "cities": {"big": {"streets": 20, "size_m": 1000.0,
                                                                          "seed": 3}}})
    d = city_params(_smoke(), lean.cities["big"], lean)
    assert (d["world"]["streets"], d["world"]["size_m"], d["world"]["seed"]) == (20, 1000.0, 3)
    assert d["drives"]["map"]["spacing_m"] == d["drives"]["query"]["spacing_m"] == 1.0
    assert d["train"]["micro_batch"] == LEAN_MICRO_BATCH and d["train"]["stream_images"]
    assert d["localize"]["low_memory"]
    # A 1 km street at 0.9 × 1.5 m/s: four times its drive, 2,963 s, not the smoke's 120 s.
    assert d["sim"]["max_time_per_street_s"] == 2963.0
    params_from_dict(d)


def test_a_city_the_pipeline_cannot_build_or_a_recorded_base_is_refused():
    p = scale_params_from_dict({"cities": {"tiny": {"streets": 4, "size_m": 10.0}}})
    with pytest.raises(ParamsError, match="world.size_m"):
        city_params(_smoke(), p.cities["tiny"], p)
    kitti = _smoke()
    kitti["data"]["source"] = "kitti"
    kitti["robustness"]["variants"] = []
    ok = scale_params_from_dict({"cities": {"c": SMOKE_CITY}})
    with pytest.raises(ParamsError, match="data.source"):
        city_params(kitti, ok.cities["c"], ok)


def test_a_study_stage_with_a_bad_params_file_writes_nothing_and_exits_2(tmp_path: Path):
    (tmp_path / "params.yaml").write_text("cities:\n  c4: {streets: 4, size_m: 100.0, lanes: 2}\n")
    shutil.copy(SMOKE_PARAMS, tmp_path / "base.yaml")
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "scale_configure.py"), "c4"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == ["params error: cities.c4.lanes: unknown key (got 2)"]
    (tmp_path / "params.yaml").write_text("base: base.yaml\ncities:\n  c4: {streets: 2, size_m: 40.0}\n")
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "scale_configure.py"), "c10"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "allowed: one of c4" in proc.stderr
    assert not (tmp_path / "cities").exists()


def test_database_rows_count_every_block_of_views():
    p = load_params(SMOKE_PARAMS)
    kinds = ["frame", "lidar25d", "lidar25d_thinned", "lidar25d_fov", "lidar25d_fov_back",
             "lidar25d_fov_yaw-5", "lidar25d_fov_yaw+5", "lidar25d_fov_back_yaw-5", "lidar25d_fov_back_yaw+5",
             "lidar25d_fov_yaw-5_pixels"]
    # lidar: its views, turned round, and the fog-thinned views both ways
    assert database_rows("lidar", p, 10, kinds) == 40
    assert database_rows("lidar_icp", p, 10, kinds) == 40
    assert database_rows("scancontext", p, 10, kinds) == database_rows("oracle", p, 10, kinds) == 10
    # depth25d: the forward and backward wedges, each also turned by the two yaws
    assert database_rows("depth25d", p, 10, kinds) == 60
    flat = p.model_copy(update={"localize": p.localize.model_copy(update={"rotate_database": False,
                                                                          "thinned_views": False})})
    assert database_rows("lidar", flat, 10, kinds) == 10


def _row(name: str, streets: int, size_m: float, acc: float) -> dict:
    p = load_params(SMOKE_PARAMS)
    p = p.model_copy(update={"world": p.world.model_copy(update={"streets": streets, "size_m": size_m})})
    sim = {d: {"frames": 10, "metres_driven": 20.0, "min_street_coverage": 0.98, "collisions": 0}
           for d in ("map", "query")}
    figures = {"street_accuracy": acc, "recall1_5m": acc - 0.1, "recall1_10m": acc, "med_m": 2.0,
               "median_m": 1.0, "macro_f1": 0.5}
    metrics = {"drives": {"lidar": figures, "scancontext": figures},
               "drives_tracked": {"lidar": {**figures, "first_fix_m": 7.0}}}
    return city_figures(name, p, sim, metrics, ["frame", "lidar25d", "lidar25d_thinned"])


def test_the_summary_orders_the_cities_by_area_and_tables_every_mode(tmp_path: Path):
    big, small = _row("big", 10, 500.0, 0.9), _row("small", 4, 100.0, 1.0)
    assert big["grid"] == "5x5" and big["area_km2"] == 0.25
    assert "macro_f1" not in big["single_frame"]["lidar"] and big["tracked"]["lidar"]["first_fix_m"] == 7.0
    for row in (big, small):
        (tmp_path / f"{row['city']}.json").write_text(json.dumps(row))
    rows = read_cities(tmp_path)
    assert [r["city"] for r in rows] == ["small", "big"]
    doc = study_document(rows)
    assert doc["single_frame"]["lidar"] == {"small": small["single_frame"]["lidar"],
                                            "big": big["single_frame"]["lidar"]}
    md = study_markdown(rows)
    assert "| `lidar` | 1.000 | 0.900 |" in md and "| `lidar` | 7.00 m | 7.00 m |" in md
    plot_study(rows, tmp_path / "a.png")
    plot_study(rows, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_the_measuring_wrapper_reports_the_largest_worker_and_passes_the_exit_status():
    child = ("import multiprocessing as mp, sys\n"
             "def hold():\n    b = bytearray(300 * 2**20)\n    b[::4096] = b'x' * len(b[::4096])\n"
             "if __name__ == '__main__':\n    w = mp.get_context('spawn').Process(target=hold)\n"
             "    w.start(); w.join(); sys.exit(3)\n")
    rc, measured = measure_command([sys.executable, "-c", child])
    assert rc == measured["exit_status"] == 3
    assert measured["peak_rss_mib"] >= 300 and measured["wall_s"] > 0


_run = run_ok


@pytest.mark.slow
def test_the_study_runs_the_pipelines_own_stages_in_each_city(tmp_path: Path, smoke_pipeline: SmokeRun):
    """The study on one city, the smoke params' own, in a clone: its every stage's outputs
    have the hashes the pipeline's ``dvc repro`` gives on those params (the smoke pipeline's
    run, tests/conftest.py), its figures are the pipeline's metrics, and each stage's wall
    time and memory are measured."""
    results = ("scale/dvc.lock", "scale/cities/", "scale/results/", "scale/measured/")
    smoke_clone(tmp_path, results, {"scale/params.yaml": yaml.safe_dump(
        {"base": "../params.yaml", "spacing_m": 2.0, "memory": "base", "cities": {"smoke": SMOKE_CITY}})})

    _run(["dvc", "repro", "scale/dvc.yaml"], tmp_path)
    study = yaml.safe_load((tmp_path / "scale" / "dvc.lock").read_text())["stages"]
    pipeline = yaml.safe_load(smoke_pipeline.lock)["stages"]  # the pipeline itself, on the same params
    for name in ("simulate", "images", "train", "train_retrieval", "localize", "vote", "track", "evaluate"):
        outs = {o["path"]: o["md5"] for o in study[f"{name}@smoke"]["outs"]}
        assert outs == {o["path"]: o["md5"] for o in pipeline[name]["outs"]}, name
    city = tmp_path / "scale" / "cities" / "smoke"
    assert (city / "reports" / "metrics.json").read_bytes() == smoke_pipeline.metrics

    metrics = json.loads(smoke_pipeline.metrics)
    doc = json.loads((tmp_path / "scale" / "results" / "scale.json").read_text())
    (row,) = doc["cities"]
    assert (row["city"], row["streets"], row["spacing_m"]) == ("smoke", 2, 2.0)
    assert set(row["single_frame"]) == set(metrics["drives"])
    assert set(row["tracked"]) == set(metrics["drives_tracked"])
    assert row["single_frame"]["lidar"]["recall1_5m"] == metrics["drives"]["lidar"]["recall1_5m"]
    assert row["tracked"]["lidar_icp"]["first_fix_m"] == metrics["drives_tracked"]["lidar_icp"]["first_fix_m"]
    for name in ("simulate", "images", "train", "train_retrieval", "localize", "vote", "track", "evaluate"):
        measured = json.loads((tmp_path / "scale" / "measured" / "smoke" / f"{name}.json").read_text())
        assert measured["exit_status"] == 0 and measured["wall_s"] > 0 and measured["peak_rss_mib"] > 50
    assert (tmp_path / "scale" / "results" / "scale.png").stat().st_size > 0
    status = json.loads(_run(["dvc", "status", "scale/dvc.yaml", "--json"], tmp_path).stdout or "{}")
    assert status == {}
