"""End to end: `dvc repro` of the real pipeline on the smoke config in a temporary clone."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import pytest
import yaml

from streetloc.core.io import read_pcd_with_intensity
from streetloc.core.protocols import DriveFrames
from streetloc.place.modes import MODES
from tests.conftest import ROOT, SmokeRun, run_ok

pytestmark = pytest.mark.slow


_run = run_ok


@pytest.fixture(scope="module")
def clone(smoke_pipeline: SmokeRun) -> Path:
    """The smoke pipeline's clone (tests/conftest.py), after its ``dvc repro``."""
    return smoke_pipeline.path


def _out_hashes(clone: Path) -> dict:
    lock = yaml.safe_load((clone / "dvc.lock").read_text())
    return {stage: [(o["path"], o["md5"]) for o in body["outs"]] for stage, body in lock["stages"].items()}


def test_simulate_records_both_drives_over_every_street(clone: Path):
    metrics = json.loads((clone / "reports" / "simulate_metrics.json").read_text())
    params = yaml.safe_load((clone / "params.yaml").read_text())
    for drive in ("map", "query"):
        raw = clone / "data" / "raw" / drive
        poses = pd.read_csv(raw / "poses.csv")
        assert {"frame", "time_s", "x", "y", "z", "yaw", "street", "s_m", "condition"} <= set(poses.columns)
        assert sorted(poses["street"].unique()) == list(range(1, params["world"]["streets"] + 1))
        n = len(poses)
        assert n == metrics[drive]["frames"] > 0
        for sub, ext in (("rgb", "png"), ("depth", "png"), ("lidar", "pcd")):
            assert sorted(p.name for p in (raw / sub).iterdir()) == [f"{i:06d}.{ext}" for i in range(n)]
        lines = (raw / "groundtruth.tum").read_text().splitlines()
        tum = [ln.split() for ln in lines if not ln.startswith("#")]
        assert len(tum) == n and all(len(row) == 8 for row in tum)
        summary = json.loads((raw / "summary.json").read_text())
        assert all(s["coverage"] >= 0.9 for s in summary["streets"].values())
        # Scans are PCDs with an 8-bit intensity per return that Open3D reads back.
        pcd = raw / "lidar" / "000000.pcd"
        assert b"FIELDS x y z intensity" in pcd.read_bytes()[:200]
        points, intensity = read_pcd_with_intensity(pcd)
        assert len(points) == len(intensity) > 0 and intensity.max() <= 255
        assert np.array_equal(intensity, np.round(intensity)) and intensity.max() > intensity.min()
        assert summary["collisions"] == 0
    assert (clone / "reports" / "simulate" / "city_map.png").stat().st_size > 10_000


def test_forced_rerun_is_bit_identical(clone: Path):
    before = _out_hashes(clone)
    metrics = (clone / "reports" / "simulate_metrics.json").read_bytes()
    _run(["dvc", "repro", "--force", "simulate"], clone)
    assert _out_hashes(clone) == before
    assert (clone / "reports" / "simulate_metrics.json").read_bytes() == metrics


def test_metrics_diff_is_readable(clone: Path):
    proc = _run(["dvc", "metrics", "show", "--json"], clone)
    assert "min_street_coverage" in proc.stdout


def test_images_are_aligned_with_the_poses(clone: Path):
    from PIL import Image

    for drive in ("map", "query"):
        poses = pd.read_csv(clone / "data" / "raw" / drive / "poses.csv")
        index = pd.read_csv(clone / "data" / "images" / drive / "index.csv")
        assert index["frame"].tolist() == poses["frame"].tolist()
        for kind in ("lidar25d", "lidar25d_fov", "fusion", "depth25d"):
            files = sorted((clone / "data" / "images" / drive / kind).iterdir())
            assert len(files) == len(poses)
            img = Image.open(files[len(files) // 2])
            assert img.size == (224, 224) and img.mode == "RGB"
        assert (index["lidar25d_pixels"] > 50).all()
    assert (clone / "reports" / "images" / "fig8_panel.png").stat().st_size > 10_000


def test_images_stage_rejects_a_corrupt_point_cloud(clone: Path, tmp_path: Path):
    work = tmp_path / "work"
    shutil.copytree(clone / "data" / "raw", work / "data" / "raw")
    shutil.copy(clone / "params.yaml", work / "params.yaml")
    bad = work / "data" / "raw" / "map" / "lidar" / "000003.pcd"
    bad.write_bytes(b"not a point cloud\n")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "images.py")], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1
    assert "data/raw/map/lidar/000003.pcd" in proc.stderr.strip().splitlines()[-1]
    assert not (work / "data" / "images").exists()
    bad.write_bytes(b"")
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "images.py")], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1 and "000003.pcd" in proc.stderr


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 3])


def _drop_column(path: Path, column: str) -> None:
    pd.read_csv(path).drop(columns=[column]).to_csv(path, index=False)


def _nan_cloud(path: Path) -> None:
    from streetloc.core.io import write_pcd

    write_pcd(path, np.array([[1.0, 2.0, 0.5], [np.nan, 1.0, 0.2]]))


CORRUPTIONS = {  # what is broken → (file to break, how, what the message names)
    "truncated RGB PNG": ("data/raw/map/rgb/000004.png", _truncate, "data/raw/map/rgb/000004.png"),
    "truncated depth PNG": ("data/raw/map/depth/000002.png", _truncate, "data/raw/map/depth/000002.png"),
    "NaN in a point cloud": ("data/raw/map/lidar/000001.pcd", _nan_cloud, "data/raw/map/lidar/000001.pcd"),
    "missing frame": ("data/raw/query/lidar/000005.pcd", Path.unlink, "data/raw/query/lidar/000005.pcd"),
    "poses.csv without yaw": ("data/raw/map/poses.csv", lambda p: _drop_column(p, "yaw"), "poses.csv: "
                              "missing column(s) yaw"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_images_stage_names_the_broken_input_and_writes_nothing(clone: Path, tmp_path: Path, case: str):
    rel, corrupt, named = CORRUPTIONS[case]
    work = tmp_path / "work"
    shutil.copytree(clone / "data" / "raw", work / "data" / "raw")
    shutil.copy(clone / "params.yaml", work / "params.yaml")
    corrupt(work / rel)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "images.py")], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr[-2000:]
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("input error:") and named in last
    assert not (work / "data" / "images").exists()
    assert not any(".tmp-" in p.name for p in (work / "data").iterdir())


def test_train_stage_names_a_truncated_image(clone: Path, tmp_path: Path):
    work = tmp_path / "work"
    shutil.copytree(clone / "data" / "images", work / "data" / "images")
    shutil.copy(clone / "params.yaml", work / "params.yaml")
    _truncate(work / "data" / "images" / "map" / "lidar25d" / "000003.png")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "train.py")], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1
    assert "data/images/map/lidar25d/000003.png" in proc.stderr.strip().splitlines()[-1]
    models = work / "models"  # at most the empty folder its output would go in
    assert not models.exists() or not any(models.iterdir())


METRIC_KEYS = {"n_queries", "street_accuracy", "macro_f1", "paper_mse", "med_m", "mse_m2", "median_m",
               "p95_m", "recall1_5m", "recall1_10m", "recall1_25m", "success_2m"}


def _tum(path: Path) -> list[list[str]]:
    return [ln.split() for ln in path.read_text().splitlines() if not ln.startswith("#")]


SWEPT = {"paper", "lidar", "rgbd", "depth25d", "depth25d_dense", "oracle", "pixels", "scancontext",
         "lidar_icp", "depth25d_icp", "lidar_retrieval", "lidar_retrieval_icp"}
ALL_MODES = SWEPT | {"lidar_retrieval_rerank", "lidar_union_rerank", "depth25d_rerank"}
TRACKED = {"paper", "lidar", "rgbd", "depth25d", "pixels", "scancontext", "lidar_icp", "depth25d_icp",
           "lidar_retrieval", "lidar_retrieval_icp"}


def test_metrics_cover_every_mode_and_protocol(clone: Path):
    metrics = json.loads((clone / "reports" / "metrics.json").read_text())
    assert set(metrics) == {"drives", "random70", "drives_tracked"}
    for protocol, modes in metrics.items():
        assert set(modes) == (TRACKED if protocol == "drives_tracked" else ALL_MODES), protocol
        for mode, values in modes.items():
            keys = METRIC_KEYS | ({"first_fix_m"} if protocol == "drives_tracked" else set())
            assert set(values) == keys, (protocol, mode)
            assert values["n_queries"] > 0 and 0.0 <= values["street_accuracy"] <= 1.0
    # The oracle is the floor of every retrieval's mean error (ICP refines past it).
    drives = metrics["drives"]
    assert all(drives[m]["med_m"] >= drives["oracle"]["med_m"] - 1e-6 for m in drives
               if MODES[m].kind != "icp")
    assert all(metrics["drives_tracked"][m]["n_queries"] == drives[m]["n_queries"] for m in TRACKED)
    report = (clone / "reports" / "report.md").read_text()
    assert "Table III" in report and "98.15 %" in report and "| lidar |" in report.replace("`", "")


def test_retrieval_descriptors_train_on_the_map_database_only(clone: Path):
    """No query frame enters a descriptor's training, in either protocol."""
    from streetloc.cnn.retrieval import load_descriptor
    from streetloc.config.params import load_params
    from streetloc.core.protocols import PROTOCOLS, protocol_frames

    p = load_params(clone / "params.yaml")
    map_index = pd.read_csv(clone / "data" / "images" / "map" / "index.csv")
    query_index = pd.read_csv(clone / "data" / "images" / "query" / "index.csv")
    for protocol in PROTOCOLS:
        db, db_drive, queries, q_drive = protocol_frames(protocol, map_index, query_index,
                                                         p.train.split_train_fraction, p.train.split_seed)
        _, cfg, meta = load_descriptor(clone / "models" / "retrieval" / f"{protocol}_lidar25d.pt")
        assert meta["drive"] == db_drive == "map" and meta["train_frames"] == db["frame"].tolist()
        if q_drive == meta["drive"]:  # random70: the queries are the map drive's other 30 %
            assert not set(meta["train_frames"]) & set(queries["frame"].tolist())
        assert cfg.dim == p.retrieval.dim
        curve = pd.read_csv(clone / "reports" / "train_retrieval" / f"{protocol}_lidar25d.csv")
        assert len(curve) > 0 and (curve["triplets"] > 0).all()


def test_the_track_stage_reads_track_neighbours_views_per_query(clone: Path):
    """Each CNN and pixel mode saves every query's ``localize.track_neighbours`` nearest views
    (distinct, ascending distances), not only the vote's ``k``."""
    import numpy as np
    import yaml

    loc = yaml.safe_load((clone / "params.yaml").read_text())["localize"]
    assert loc["track_neighbours"] > loc["k"]
    for mode in ("lidar", "depth25d", "paper", "pixels"):
        z = np.load(clone / "data" / "neighbours" / f"drives_{mode}.npz")
        views, dist = z["views"], z["distances"]
        # At least as many database rows as map frames; a view seen in two blocks (a thinned
        # copy) is kept once, the rest of the row padded with -1.
        assert views.shape[1] >= min(loc["track_neighbours"], len(z["map_frames"])), mode
        assert (views[:, 0] >= 0).all()
        for row, d in zip(views, dist):
            kept = row >= 0
            assert len(set(row[kept])) == kept.sum() and (np.diff(d[kept]) >= 0).all()


def test_modes_with_one_database_build_its_index_once(clone: Path, monkeypatch):
    """``depth25d`` and ``depth25d_dense`` search the same map wedges with the same model: the
    index is built once and gives both modes the tables they get from an index of their own
    (and the pipeline saved: the localize stage's tables)."""
    import streetloc.place.localizer as loc
    from streetloc.config.params import load_params
    from streetloc.imaging.image_files import read_index
    from streetloc.imaging.kinds import split_turned_view
    from streetloc.place.modes import MODES

    p = load_params(clone / "params.yaml")
    db, queries = read_index(clone / "data" / "images", "map"), read_index(clone / "data" / "images", "query")
    assert any(split_turned_view(c)[1] for c in db.columns)  # the turned wedges are in the smoke run
    built_for = []
    real = loc.database_index
    monkeypatch.setattr(loc, "database_index",
                        lambda mode, *a: built_for.append(mode.query) or real(mode, *a))
    images = clone / "data" / "images"
    model = clone / "models" / "table1" / "drives_lidar25d_fov.pt"
    shared: dict = {}
    tables = {name: loc.localize_mode(MODES[name], db, images / "map", queries, images / "query", model,
                                      p.localize, built=shared)[0] for name in ("depth25d", "depth25d_dense")}
    assert built_for == ["depth25d"]
    own = loc.localize_mode(MODES["depth25d_dense"], db, images / "map", queries, images / "query", model,
                            p.localize)[0]
    assert built_for == ["depth25d", "depth25d_dense"]
    pd.testing.assert_frame_equal(tables["depth25d_dense"], own)
    for name, table in tables.items():
        saved = pd.read_csv(clone / "reports" / "queries" / f"drives_{name}.csv")
        written = table.to_csv(index=False, float_format="%.6f")  # as the stage writes it
        pd.testing.assert_frame_equal(pd.read_csv(io.StringIO(written)), saved)


class _IcpInputs(NamedTuple):
    params: object
    database: DriveFrames
    query: DriveFrames
    sensors: dict
    targets: Path
    tables: dict  # lidar and depth25d, single frame, as localize makes them
    near: dict  # their saved nearest views
    poses: pd.DataFrame  # the query drive's


def _icp_inputs(clone: Path) -> _IcpInputs:
    """What the ICP modes of the smoke clone's query drive read, single frame and tracked."""
    from streetloc.config.params import load_params
    from streetloc.imaging.image_files import read_index
    from streetloc.place.localizer import localize_all
    from streetloc.place.modes import ICP_TARGETS
    from streetloc.tracking.drive_tracking import read_neighbours

    p = load_params(clone / "params.yaml")
    images, raw = clone / "data" / "images", clone / "data" / "raw"
    db, queries = read_index(images, "map"), read_index(images, "query")
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    database = DriveFrames(db, raw / "map", images / "map")
    query = DriveFrames(queries, raw / "query", images / "query")
    tables = localize_all(database, query, clone / "models", "drives", p.localize, sensors,
                          modes=("lidar", "depth25d"))
    near = {m: read_neighbours(clone / "data" / "neighbours" / f"drives_{m}.npz", queries["frame"].to_numpy(),
                               db["frame"].to_numpy()) for m in ("lidar", "depth25d")}
    return _IcpInputs(p, database, query, sensors, clone / "data" / "features" / f"drives_{ICP_TARGETS}.npz",
                      tables, near, pd.read_csv(raw / "query" / "poses.csv"))


def test_icp_tables_do_not_depend_on_the_thread_count(clone: Path):
    """``localize.icp_threads`` and ``track.icp_threads`` change how many registrations run at
    once, not their results: one thread and three give the tables the stages wrote with two."""
    from streetloc.icp.query_icp import refine_with_icp
    from streetloc.icp.registration import icp_spec
    from streetloc.place.modes import MODES
    from streetloc.tracking.bayes_filter import TrackSpec
    from streetloc.tracking.drive_tracking import track_all

    p, database, query, sensors, targets, tables, near, poses = _icp_inputs(clone)
    assert p.localize.icp_threads == p.track.icp_threads == 2
    for name in ("lidar_icp", "depth25d_icp"):
        mode = MODES[name]
        saved = (clone / "reports" / "queries" / f"drives_{name}.csv").read_text()
        for threads in (1, 3):
            table = refine_with_icp(tables[mode.refines], database, query, icp_spec(mode.cloud), targets,
                                    True,
                                    mode.cloud, sensors, threads)
            assert table.to_csv(index=False, float_format="%.6f") == saved, (name, threads)
    assert poses["segment"].nunique() >= 2  # the threads get segments of their own
    for threads in (1, 3):
        spec = TrackSpec(**{**p.track.model_dump(), "icp_threads": threads})
        tracked = track_all(database, query, poses, near, spec, sensors, targets)
        for name in ("lidar_icp", "depth25d_icp"):
            saved = (clone / "reports" / "tracked" / f"{name}.csv").read_text()
            assert tracked[name].to_csv(index=False, float_format="%.6f") == saved, (name, threads)


def test_icp_tables_do_not_depend_on_shared_query_clouds(clone: Path):
    """A query drive's ICP sources made once and shared by every ICP mode, single frame and
    tracked (as the variant stages share them, each within its stage), whole or within a
    budget that keeps only some, give the tables the stages wrote."""
    from streetloc.icp.query_icp import QueryClouds, refine_with_icp
    from streetloc.icp.registration import icp_spec
    from streetloc.place.modes import MODES
    from streetloc.tracking.bayes_filter import TrackSpec
    from streetloc.tracking.drive_tracking import track_all

    p, database, query, sensors, targets, tables, near, poses = _icp_inputs(clone)
    whole = QueryClouds()
    refine_with_icp(tables["lidar"], database, query, icp_spec("lidar"), targets, True, "lidar", sensors, 1,
                    whole)
    budget = whole.kept_bytes // 3
    for clouds in (QueryClouds(), QueryClouds(budget)):
        for name in ("lidar_icp", "depth25d_icp"):
            mode = MODES[name]
            table = refine_with_icp(tables[mode.refines], database, query, icp_spec(mode.cloud), targets,
                                    True, mode.cloud, sensors, 2, clouds)
            saved = (clone / "reports" / "queries" / f"drives_{name}.csv").read_text()
            assert table.to_csv(index=False, float_format="%.6f") == saved, (name, clouds.budget_bytes)
        tracked = track_all(database, query, poses, near, TrackSpec(**p.track.model_dump()), sensors, targets,
                            clouds=clouds)
        for name in ("lidar_icp", "depth25d_icp"):
            saved = (clone / "reports" / "tracked" / f"{name}.csv").read_text()
            written = tracked[name].to_csv(index=False, float_format="%.6f")
            assert written == saved, (name, clouds.budget_bytes)
        assert clouds.kept_bytes <= clouds.budget_bytes
    assert len(whole) == len(query.rows) and 0 < len(clouds) < len(query.rows)


def test_trajectories_share_the_query_timestamps(clone: Path):
    import numpy as np

    gt = _tum(clone / "data" / "raw" / "query" / "groundtruth.tum")
    for mode in ("paper", "lidar", "rgbd", "depth25d", "oracle", "tracked_depth25d", "tracked_lidar_icp"):
        est = _tum(clone / "reports" / "trajectories" / f"{mode}.tum")
        assert [row[0] for row in est] == [row[0] for row in gt] and all(len(row) == 8 for row in est)
    # Translation errors computed from the two TUM files (as evo_ape would, no alignment)
    # are the per-query errors of the localize stage.
    table = pd.read_csv(clone / "reports" / "queries" / "drives_lidar.csv")
    est_rows = _tum(clone / "reports" / "trajectories" / "lidar.tum")
    est = np.array([[float(v) for v in row[1:3]] for row in est_rows])
    ref = np.array([[float(v) for v in row[1:3]] for row in gt])
    np.testing.assert_allclose(np.linalg.norm(est - ref, axis=1), table["error_m"], atol=1e-5)
    tracked = pd.read_csv(clone / "reports" / "tracked" / "depth25d_icp.csv")
    est = np.array([[float(v) for v in row[1:3]] for row in _tum(clone / "reports" / "trajectories" /
                                                                  "tracked_depth25d_icp.tum")])
    np.testing.assert_allclose(np.linalg.norm(est - ref, axis=1), tracked["error_m"], atol=1e-5)


def test_a_reranked_match_is_one_of_its_modes_candidates(clone: Path):
    """The re-ranking modes answer with one of their candidates (their base mode's first five
    distinct views, then those of the mode pooled with it), the registration the ICP mode's
    where that view is the top-1."""
    from streetloc.place.matches import read_matches
    from streetloc.place.rerank import candidate_views, pooled_candidates

    matches = read_matches(clone / "data" / "matches", "drives_")
    for name, icp in (("lidar_retrieval_rerank", "lidar_retrieval_icp"),
                      ("lidar_union_rerank", "lidar_retrieval_icp"), ("depth25d_rerank", "depth25d_icp")):
        mode = MODES[name]
        table = pd.read_csv(clone / "reports" / "queries" / f"drives_{name}.csv")
        own = pd.read_csv(clone / "reports" / "queries" / f"drives_{icp}.csv")
        candidates = candidate_views(matches[mode.refines], mode.rerank)
        if mode.also:
            candidates = pooled_candidates(candidates, candidate_views(matches[mode.also], mode.rerank))
        ranks = table["rerank_rank"].to_numpy()
        rows = np.arange(len(ranks))
        np.testing.assert_array_equal(table["top1_frame"], candidates["frame"][rows, ranks])
        assert candidates["new"][rows, ranks].all()  # a view listed twice: the first listing
        # At the top-1 the registration is the ICP mode's; the LiDAR re-ranking modes accept
        # moves up to 5 m, so it may be kept there where the ICP mode's 2 m check rejects it.
        top = ranks == 0
        kept = top & ((own["icp_accepted"] == 1).to_numpy() | (mode.max_correction_m is None))
        for col in ("icp_fitness", "top1_frame"):
            np.testing.assert_array_equal(table[col].to_numpy()[top], own[col].to_numpy()[top], col)
        for col in ("pred_x", "pred_y", "pred_yaw", "icp_accepted"):
            np.testing.assert_array_equal(table[col].to_numpy()[kept], own[col].to_numpy()[kept], col)
        assert (table["icp_accepted"] >= own["icp_accepted"])[top].all()
        assert ((ranks == 0) | (table["icp_accepted"] == 1)).all()  # moved only to an accepted view
        assert (table["icp_fitness"] >= own["icp_fitness"] - 1e-12)[own["icp_accepted"] == 1].all()
    # Pooling adds candidates: the kept fit is at least the single list's wherever that was accepted.
    union, single = (pd.read_csv(clone / "reports" / "queries" / f"drives_{m}.csv")
                     for m in ("lidar_union_rerank", "lidar_retrieval_rerank"))
    assert (union["icp_fitness"] >= single["icp_fitness"])[single["icp_accepted"] == 1].all()


def test_robustness_sweep_runs_on_the_smoke_params(clone: Path):
    params = yaml.safe_load((clone / "params.yaml").read_text())
    rob = json.loads((clone / "reports" / "robustness.json").read_text())
    assert list(rob) == ["clear"] + params["robustness"]["variants"]
    for variant, modes in rob.items():
        assert set(modes) == SWEPT | {f"{m}@tracked" for m in TRACKED}  # re-ranking: single frame only
        assert all(set(v) == METRIC_KEYS | ({"first_fix_m"} if "@" in m else set())
                   for m, v in modes.items()), variant
    # A black camera cannot localize; the LiDAR modes do not care.
    assert rob["blackout"]["lidar"] == rob["clear"]["lidar"]
    assert "## Robustness" in (clone / "reports" / "report.md").read_text()
    # A sensor fault faults the clear recording: only the faulted sensor is run again and stored.
    runs = {v: json.loads((clone / "reports" / "robustness_modes" / f"{v}.json").read_text())
            for v in params["robustness"]["variants"]}
    assert runs["dropout_25"]["run"] == ["lidar", "lidar_retrieval", "lidar_retrieval_icp", "pixels",
                                         "scancontext", "lidar_icp"]
    assert runs["blackout"]["run"] == ["paper", "rgbd", "depth25d", "depth25d_dense", "depth25d_icp"]
    assert rob["dropout_25"]["rgbd"] == rob["clear"]["rgbd"]
    assert rob["dropout_25"]["depth25d@tracked"] == rob["clear"]["depth25d@tracked"]
    assert sorted(p.name for p in (clone / "data" / "robustness" / "dropout_25" / "raw" / "query").iterdir()
                  if p.is_dir()) == ["lidar"]
    # Fog changes both sensors and the trajectory (the controller sees the fog's LiDAR).
    assert runs["fog_mor30"]["run"] == [m for m in rob["clear"] if "@" not in m]
    assert runs["fog_mor30"]["unchanged_recordings"] == []


def test_faults_act_on_the_recording_not_on_the_drive(clone: Path, tmp_path: Path):
    """Driving with sensor faults gives the clear drive's trajectory, and frames byte-identical
    to the clear recording faulted afterwards (what the robustness variants do)."""
    from streetloc.config.params import load_params
    from streetloc.sensor_models.faults import fault_recording
    from streetloc.sim.recording import simulate

    params = load_params(clone / "params.yaml")
    query = params.drives.query.model_copy(update={"lidar_dropout": 0.3, "lidar_range_sigma_m": 0.05,
                                                   "camera_exposure": 0.5})
    faulty = params.model_copy(update={"drives": params.drives.model_copy(update={"query": query}),
                                       "sim": params.sim.model_copy(update={"workers": 1})})
    simulate(faulty.simulation, tmp_path / "driven", drives=("query",))
    fault_recording(clone / "data" / "raw" / "query", tmp_path / "faulted" / "query", query,
                    params.lidar.min_range_m)
    clear = clone / "data" / "raw" / "query"
    driven, faulted = tmp_path / "driven" / "query", tmp_path / "faulted" / "query"
    assert (driven / "poses.csv").read_bytes() == (clear / "poses.csv").read_bytes()
    names = sorted(f.relative_to(driven) for sub in ("lidar", "rgb", "depth")
                   for f in (driven / sub).iterdir())
    assert len(names) > 20
    assert all((driven / n).read_bytes() == (faulted / n).read_bytes() for n in names)


def test_same_recording_names_the_sensors_that_changed(clone: Path, tmp_path: Path):
    from streetloc.sensor_models.faults import same_recording_of

    clear = clone / "data" / "raw" / "query"
    copy = tmp_path / "query"
    shutil.copytree(clear, copy)
    poses = pd.read_csv(copy / "poses.csv")
    poses["condition"] = "night"  # the condition's name is not the trajectory
    poses.to_csv(copy / "poses.csv", index=False, float_format="%.6f")
    assert same_recording_of(copy, clear, "lidar") and same_recording_of(copy, clear, "camera")
    rgb = sorted((copy / "rgb").iterdir())[3]
    rgb.write_bytes(rgb.read_bytes()[:-1] + b"\0")
    assert same_recording_of(copy, clear, "lidar") and not same_recording_of(copy, clear, "camera")
    poses.loc[5, "x"] += 0.01
    poses.to_csv(copy / "poses.csv", index=False, float_format="%.6f")
    assert not same_recording_of(copy, clear, "lidar")


def _stage_pids(parent: int) -> list[int]:
    """The python processes below ``parent`` (the stage dvc started, and its workers)."""
    import psutil

    return [p.pid for p in psutil.Process(parent).children(recursive=True)]


@pytest.mark.parametrize("target,victim,delay_s", [("images", "stage", 0.0), ("images", "stage", 1.5),
                                                   ("images", "dvc", 0.5),
                                                   ("record_variant@fog_mor30", "stage", 1.0),
                                                   ("localize_variant@fog_mor30", "exp", 0.5)])
def test_sigkilled_stage_leaves_complete_outputs_or_none(clone: Path, target: str, victim: str,
                                                         delay_s: float):
    """SIGKILL the images stage or a variant's stage (or dvc itself, or a `dvc exp run`) mid-run:
    the stage's outputs are either the previous complete ones or absent, never partial; the
    next `dvc repro` (or `dvc exp run`) completes and reproduces the same outputs bit for bit."""
    import contextlib
    import signal
    import time

    import psutil

    _run(["dvc", "repro"], clone)  # everything up to date with the clone's params first
    before = _out_hashes(clone)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "DVC_NO_ANALYTICS": "1"}
    variant = target.partition("@")[2]
    written = clone / "data" / {"record_variant": "robustness", "localize_variant": "robustness_matches",
                                "images": ""}[target.partition("@")[0]]
    run = ["dvc", "exp", "run"] if victim == "exp" else ["dvc", "repro"]
    cmd = [*run, "--force", *(["-s"] if variant else []), target]
    proc = subprocess.Popen(cmd, cwd=clone, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120

    def started() -> bool:
        """The stage is writing (a localization writes only at its end: it is running)."""
        if target.startswith("localize_variant@"):
            with contextlib.suppress(psutil.Error):  # a process gone meanwhile
                return any("stages/localize_variant.py" in " ".join(psutil.Process(pid).cmdline())
                           for pid in _stage_pids(proc.pid))
            return False
        return written.is_dir() and any(".tmp-" in p.name for p in written.iterdir())
    while not started():
        assert proc.poll() is None and time.monotonic() < deadline, "the stage never started writing"
        time.sleep(0.05)
    time.sleep(delay_s)
    assert proc.poll() is None, "the stage ended before it could be killed"
    if victim in ("dvc", "exp"):
        os.killpg(proc.pid, signal.SIGKILL)
    else:
        for pid in _stage_pids(proc.pid):
            os.kill(pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    images = clone / "data" / "images"
    if target.startswith("record_variant@") and (written / variant).exists():  # the previous recording
        assert pd.read_csv(written / variant / "images" / "query" / "index.csv").shape[0] > 0
    elif target.startswith("localize_variant@") and (written / variant).exists():  # the previous matches
        assert json.loads((written / variant / "modes.json").read_text())
    elif not variant and images.exists():  # the previous outputs, complete
        for drive in ("map", "query"):
            index = pd.read_csv(images / drive / "index.csv")
            assert len(list((images / drive / "lidar25d").iterdir())) == len(index)
    _run(run, clone)
    assert _out_hashes(clone) == before
    leftovers = [p.name for p in written.iterdir() if ".tmp-" in p.name or ".old-" in p.name]
    assert leftovers == []
    _run(["dvc", "status"], clone)


def _status_after_edit(clone: Path, edit) -> tuple[dict, dict]:
    """`dvc status --json` with the clone's params edited by ``edit`` (a function of the params
    dict), after a full `dvc repro`; the params are restored. Returns (status, edited params)."""
    _run(["dvc", "repro"], clone)
    original = (clone / "params.yaml").read_text()
    data = yaml.safe_load(original)
    edit(data)
    try:
        (clone / "params.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
        status = json.loads(_run(["dvc", "status", "--json"], clone).stdout or "{}")
    finally:
        (clone / "params.yaml").write_text(original)
    return status, data


def test_a_localize_experiment_reruns_nothing_upstream(clone: Path, tmp_path: Path):
    """`dvc exp run -S localize.k=3` must not re-record, re-image, re-train, re-search or
    re-register: with only ``localize.k`` changed, `dvc status` names the two stages that vote
    and the report (which prints every param). Any other localize.* param re-runs the search,
    on the clear drive and on every variant, and nothing before it."""
    status, _ = _status_after_edit(clone, lambda d: d["localize"].update(k=3))
    assert set(status) == {"vote", "robustness_summary", "report"}, status
    status, data = _status_after_edit(clone, lambda d: d["localize"].update(pca_dims=64))
    variants = data["robustness"]["variants"]
    assert set(status) == {"localize", *(f"localize_variant@{v}" for v in variants), "report"}, status


def test_a_track_experiment_relocalizes_nothing(clone: Path):
    """With only a track.* param changed, `dvc status` names the track stages and the report
    (which prints every param), no single-frame localization: every localize_variant@… stays
    up to date."""
    status, data = _status_after_edit(clone, lambda d: d["track"].update(temperature=0.5))
    variants = data["robustness"]["variants"]
    assert set(status) == {"track", *(f"track_variant@{v}" for v in variants), "report"}, status


def test_a_new_variant_runs_only_its_own_stages(clone: Path):
    """Adding a variant to ``robustness.variants`` leaves every other variant's stages up to
    date: `dvc status` names the new variant's three stages and the two that vote and merge the
    sweep."""
    status, _ = _status_after_edit(clone, lambda d: d["robustness"]["variants"].append("noise_5cm"))
    new = {f"{kind}_variant@noise_5cm" for kind in ("record", "localize", "track")}
    assert set(status) == new | {"robustness_summary", "report"}, status


def test_queued_experiments_both_finish_and_are_listed(clone: Path, tmp_path: Path):
    """Two experiments queued (`dvc exp run --queue -S localize.k=…`) and run two at a time
    (`dvc queue start -j 2`) both finish; `dvc exp show` lists both with their headline metrics;
    the workspace's own results are left as they were."""
    import time

    _run(["dvc", "repro"], clone)
    # The run committed, as after every pipeline run: a queued experiment starts from the
    # commit, and finds the committed (cache: false) outputs there.
    _run(["git", "-c", "user.name=ci", "-c", "user.email=ci@localhost", "add", "-A"], clone)
    _run(["git", "-c", "user.name=ci", "-c", "user.email=ci@localhost", "commit", "-qm", "smoke run"], clone)
    before = _out_hashes(clone)
    for k in (2, 4):
        _run(["dvc", "exp", "run", "--queue", "-n", f"k{k}", "-S", f"localize.k={k}"], clone)
    _run(["dvc", "queue", "start", "-j", "2"], clone)
    deadline = time.monotonic() + 1500
    while True:
        status = _run(["dvc", "queue", "status"], clone).stdout
        if "Queued" not in status and "Running" not in status:
            break
        assert time.monotonic() < deadline, status
        time.sleep(5)
    assert "Failed" not in status, status + _run(["dvc", "queue", "logs", "k2"], clone).stdout[-3000:]
    # A change of K re-records, re-searches and re-tracks nothing: the search keeps
    # localize.candidates views whatever K, and the tracked views are the track_neighbours
    # nearest, so only the vote and what reads its tables run.
    for k in (2, 4):
        log = _run(["dvc", "queue", "logs", f"k{k}"], clone).stdout
        assert "Running stage 'vote'" in log and "Running stage 'robustness_summary'" in log, log[-3000:]
        ran = re.findall(r"Running stage '((?:localize|\w+_variant@[\w.]+))'", log)
        assert ran == [], ran
    shown = _run(["dvc", "exp", "show", "--json"], clone).stdout
    assert {"k2", "k4"} <= set(re.findall(r'"name": "(k[24])"', shown)), shown[-3000:]
    table = _run(["dvc", "exp", "show", "--md"], clone).stdout
    assert "street_accuracy" in table and "localize.k" in table
    assert _out_hashes(clone) == before


# What an AVX2-only x86-64 machine runs, emulated on this one: numpy's AVX-512 loops off,
# oneMKL, oneDNN and ATen capped at AVX2. OPENBLAS_CORETYPE is left alone here (some
# machines set it); scripts/check_blas_kernel.py varies it on the default params.
EMULATED_AVX2_CPU = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
                     "MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2",
                     "ATEN_CPU_CAPABILITY": "avx2"}


def test_emulated_avx2_cpu_gives_the_same_outputs(clone: Path):
    """Every stage re-run under the CPU knobs writes the same bytes as the plain run."""
    _run(["dvc", "repro"], clone)
    before = _out_hashes(clone)
    env = {**os.environ, **EMULATED_AVX2_CPU, "DVC_NO_ANALYTICS": "1",
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    proc = subprocess.run(["dvc", "repro", "--force"], cwd=clone, env=env, capture_output=True, text=True,
                          timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    after = _out_hashes(clone)
    differing = sorted(stage for stage in before if before[stage] != after.get(stage))
    assert not differing, f"stages whose outputs depend on the CPU: {differing}"


# Last: it re-records with other params, which later tests would then have to re-run.
def test_serial_run_gives_the_same_outputs_as_parallel(clone: Path):
    before = _out_hashes(clone)
    data = yaml.safe_load((clone / "params.yaml").read_text())
    data["sim"]["workers"] = 1
    (clone / "params.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    _run(["dvc", "repro", "simulate"], clone)
    assert _out_hashes(clone) == before
    _run(["dvc", "status"], clone)


def _localize_recorded(clone: Path, drive: Path, out: Path, modes: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "streetloc.datasets.recorded", str(drive), "--out", str(out),
                           "--modes", modes], cwd=clone, capture_output=True, text=True, timeout=900)


def test_a_recorded_drive_copied_elsewhere_localizes_as_the_pipeline_did(clone: Path, tmp_path: Path):
    drive = tmp_path / "recorded"
    shutil.copytree(clone / "data" / "raw" / "query", drive)
    modes = "lidar,lidar_icp,depth25d,depth25d_icp,scancontext"
    proc = _localize_recorded(clone, drive, tmp_path / "out", modes)
    assert proc.returncode == 0, proc.stderr
    for mode in modes.split(","):
        ours = pd.read_csv(tmp_path / "out" / "queries" / f"{mode}.csv")
        pipeline = pd.read_csv(clone / "reports" / "queries" / f"drives_{mode}.csv")
        pd.testing.assert_frame_equal(ours, pipeline)
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "out" / "tracked" / f"{mode}.csv"),
                                      pd.read_csv(clone / "reports" / "tracked" / f"{mode}.csv"))
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    committed = json.loads((clone / "reports" / "metrics.json").read_text())
    assert metrics["drives"]["lidar"] == committed["drives"]["lidar"]
    assert metrics["drives_tracked"]["depth25d_icp"] == committed["drives_tracked"]["depth25d_icp"]
    assert (tmp_path / "out" / "trajectories" / "tracked_depth25d.tum").is_file()

    # Without its ground truth: the same estimates, and no figures that would need the truth.
    poses = pd.read_csv(drive / "poses.csv")
    blind = tmp_path / "blind"
    shutil.copytree(drive, blind)
    poses.drop(columns=["x", "y", "z", "roll", "pitch", "yaw", "qx", "qy", "qz", "qw", "street",
                        "street_name", "s_m", "lateral_m"]).to_csv(blind / "poses.csv", index=False)
    (blind / "groundtruth.tum").unlink()
    proc = _localize_recorded(clone, blind, tmp_path / "out_blind", "lidar,depth25d")
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "out_blind" / "metrics.json").exists()
    ours = pd.read_csv(tmp_path / "out_blind" / "tracked" / "depth25d.csv")
    pipeline = pd.read_csv(clone / "reports" / "tracked" / "depth25d.csv")
    assert "error_m" not in ours.columns
    np.testing.assert_array_equal(ours[["pred_x", "pred_y"]].to_numpy(),
                                  pipeline[["pred_x", "pred_y"]].to_numpy())


def test_a_drive_exported_as_kitti_and_read_back_localizes_as_the_pipeline_did(clone: Path, tmp_path: Path):
    """The query drive written as a KITTI odometry sequence (velodyne/*.bin, calib.txt, poses.txt,
    times.txt) and read back: the LiDAR modes give the pipeline's matches and estimates (float32
    scans both ways); a KITTI sequence has no street and no odometry, so no figures and no tracking."""
    query = clone / "data" / "raw" / "query"
    seq, drive = tmp_path / "kitti" / "sequences" / "00", tmp_path / "drive"
    for module, args in (("export_kitti", [str(query), str(seq)]),
                         ("import_kitti", [str(seq), str(drive), "--sensors", str(query / "sensors.json")])):
        proc = subprocess.run([sys.executable, "-m", f"streetloc.datasets.{module}", *args], cwd=clone,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
    assert len(list((seq / "velodyne").iterdir())) == len(pd.read_csv(query / "poses.csv"))
    modes = "lidar,lidar_icp,scancontext"
    proc = _localize_recorded(clone, drive, tmp_path / "out", modes)
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "out" / "metrics.json").exists() and not (tmp_path / "out" / "tracked").exists()
    for mode in modes.split(","):
        ours = pd.read_csv(tmp_path / "out" / "queries" / f"{mode}.csv")
        pipeline = pd.read_csv(clone / "reports" / "queries" / f"drives_{mode}.csv")
        estimates = [c for c in ours.columns if c.startswith("pred_")]
        assert {"pred_x", "pred_y"} <= set(estimates)
        columns = ["query_frame", *estimates]
        pd.testing.assert_frame_equal(ours[columns], pipeline[columns])


def test_a_kitti_sequence_with_lidar_odometry_is_tracked(clone: Path, tmp_path: Path):
    """A KITTI sequence has no wheel odometry: imported with ``--odometry kiss-icp`` it gets the
    LiDAR odometry of its own scans (never its ground-truth poses differenced), per continuous
    segment (``segments.txt``), and `recorded` tracks it. Only the plumbing is checked here: the
    smoke LiDAR (8 beams × 120 steps, a frame every 2 m) is too sparse for scan matching along
    a street (KISS-ICP moves about 1 m of 34); its accuracy is tested on a made scene
    (tests/test_kitti.py) and measured on the default drive (docs/recorded_drives.md)."""
    query = clone / "data" / "raw" / "query"
    seq, drive = tmp_path / "seq", tmp_path / "drive"
    for module, args in (("export_kitti", [str(query), str(seq)]),
                         ("import_kitti", [str(seq), str(drive), "--sensors", str(query / "sensors.json"),
                                           "--odometry", "kiss-icp"])):
        proc = subprocess.run([sys.executable, "-m", f"streetloc.datasets.{module}", *args], cwd=clone,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
    truth, ours = pd.read_csv(query / "poses.csv"), pd.read_csv(drive / "poses.csv")
    np.testing.assert_array_equal(ours["segment"].to_numpy(), truth["segment"].to_numpy())
    odom = ours[["odom_x", "odom_y", "odom_yaw"]].to_numpy()
    assert np.isfinite(odom).all()
    starts = np.flatnonzero(np.diff(ours["segment"].to_numpy(), prepend=-1))
    np.testing.assert_array_equal(odom[starts], 0.0)  # each segment starts at its own origin
    proc = _localize_recorded(clone, drive, tmp_path / "out", "lidar,lidar_icp")
    assert proc.returncode == 0, proc.stderr
    for mode in ("lidar", "lidar_icp"):
        tracked = pd.read_csv(tmp_path / "out" / "tracked" / f"{mode}.csv")
        assert tracked["query_frame"].tolist() == truth["frame"].tolist()


def _qemu_10() -> bool:
    qemu = shutil.which("qemu-x86_64")
    if qemu is None:
        return False
    version = subprocess.run([qemu, "--version"], capture_output=True, text=True).stdout
    found = re.search(r"version (\d+)\.", version)
    return found is not None and int(found[1]) >= 10


@pytest.mark.skipif(not _qemu_10(), reason="needs qemu-x86_64 10 or newer (scripts/install_qemu.sh)")
def test_the_kernels_give_the_same_bytes_under_an_emulated_cpu_unlike_the_host(clone: Path):
    """The weather models, faults, every image kind (turned wedges included), Scan Context, the
    Bayes filter, ICP and the CNN's features on recorded smoke frames, natively and under
    ``qemu-x86_64 -cpu <model>``, an AVX2 and FMA CPU unlike this one (Haswell on an AVX-512 or
    an AMD host, EPYC on an Intel AVX2 one: numpy, OpenBLAS, torch and glibc dispatch as there)."""
    script = ROOT / "scripts" / "check_emulated_cpu.py"
    proc = subprocess.run([sys.executable, str(script), "--frames", "3"], cwd=clone,
                          capture_output=True, text=True, timeout=1500)
    differ = "\n".join(ln for ln in proc.stdout.splitlines() if "DIFFERS" in ln)
    assert proc.returncode == 0, differ + proc.stdout[-500:] + proc.stderr[-2000:]
    assert re.search(r"all \d+ kernels give the same bytes native and under qemu -cpu \w+", proc.stdout)


def test_a_recorded_drive_with_a_missing_column_or_a_corrupt_scan_is_named(clone: Path, tmp_path: Path):
    drive = tmp_path / "recorded"
    shutil.copytree(clone / "data" / "raw" / "query", drive)
    poses = pd.read_csv(drive / "poses.csv")
    poses.drop(columns=["time_s"]).to_csv(drive / "poses.csv", index=False)
    proc = _localize_recorded(clone, drive, tmp_path / "out", "lidar")
    assert proc.returncode == 1
    line = proc.stderr.strip().splitlines()[-1]
    assert str(drive / "poses.csv") in line and "time_s" in line and not (tmp_path / "out").exists()

    poses.to_csv(drive / "poses.csv", index=False)
    (drive / "lidar" / "000002.pcd").write_bytes(b"# .PCD v0.7\nFIELDS x y z\nnot a cloud\n")
    proc = _localize_recorded(clone, drive, tmp_path / "out", "lidar")
    assert proc.returncode == 1
    line = proc.stderr.strip().splitlines()[-1]
    assert str(drive / "lidar" / "000002.pcd") in line and not (tmp_path / "out").exists()


KITTI_SMOKE = {"data.source": "kitti", "data.kitti.map": "00", "data.kitti.query": "00",
               "data.kitti.revisit_gap_s": 0.5, "data.kitti.map_spacing_m": 0.0,
               # the smoke LiDAR, as the simulator's sensors.json describes it
               "data.kitti.beams": 8, "data.kitti.elevation_deg": [-15.0, 15.0],
               "data.kitti.azimuth_steps": 120, "data.kitti.min_range_m": 0.1, "data.kitti.max_range_m": 30.0,
               "data.kitti.mount_height_m": 0.55,
               "robustness.variants": [], "images.thinned_mor_m": 0.0, "localize.thinned_views": False,
               "train.labels": "place"}


def test_the_pipeline_runs_on_a_kitti_sequence_in_place_of_the_simulator(clone: Path, tmp_path: Path):
    """``data.source: kitti`` on the smoke map and query drives written as one KITTI sequence (the
    one-sequence revisit protocol: the map's frames the database, the query drive's the
    revisits): every stage runs on the recorded scans, with the LiDAR modes only, no street
    figures, and Scan Context (no training) finds the same map frames as on the simulator's data."""
    raw = clone / "data" / "raw"
    seq = tmp_path / "kitti" / "sequences" / "00"
    proc = subprocess.run([sys.executable, "-m", "streetloc.datasets.export_kitti", str(raw / "map"),
                           str(raw / "query"), str(seq)], cwd=clone, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    dst = tmp_path / "recorded"
    files = subprocess.run(["git", "ls-files", "-z"], cwd=clone, capture_output=True, text=True,
                           check=True).stdout.split("\0")
    for rel in filter(None, files):
        if (clone / rel).is_file():  # (not the committed results DVC has since replaced)
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(clone / rel, dst / rel)
    params = yaml.safe_load((dst / "params.yaml").read_text())
    for key, value in {**KITTI_SMOKE, "data.kitti.root": str(tmp_path / "kitti"),
                       "data.kitti.map_frames": len(pd.read_csv(raw / "map" / "poses.csv"))}.items():
        *path, last = key.split(".")
        node = params
        for k in path:
            node = node[k]
        node[last] = value
    (dst / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    git = ["git", "-c", "user.name=ci", "-c", "user.email=ci@localhost"]
    subprocess.run(["git", "init", "-q"], cwd=dst, check=True)
    subprocess.run(git + ["add", "-A"], cwd=dst, check=True)
    subprocess.run(git + ["commit", "-qm", "kitti"], cwd=dst, check=True)
    _run(["dvc", "repro"], dst)

    from streetloc.core.protocols import NO_STREET
    from streetloc.evaluation.tables import STREET_METRICS
    from streetloc.place.modes import TRACKED_MODES, modes_for_sensors

    sim_query = pd.read_csv(raw / "query" / "poses.csv")
    query = pd.read_csv(dst / "data" / "raw" / "query" / "poses.csv")
    assert len(query) == len(sim_query) and (query["street"] == NO_STREET).all()
    assert np.isfinite(query[["odom_x", "odom_y", "odom_yaw"]].to_numpy()).all()  # KISS-ICP's
    metrics = json.loads((dst / "reports" / "metrics.json").read_text())
    lidar_modes = modes_for_sensors(("lidar",))
    assert tuple(metrics["drives"]) == lidar_modes
    assert set(metrics["drives_tracked"]) == {m for m in TRACKED_MODES if m in lidar_modes}
    for modes in metrics.values():
        for figures in modes.values():
            assert not set(STREET_METRICS) & set(figures) and "recall1_5m" in figures
    ours = pd.read_csv(dst / "reports" / "queries" / "drives_scancontext.csv")
    sim = pd.read_csv(clone / "reports" / "queries" / "drives_scancontext.csv")
    np.testing.assert_allclose(ours[["pred_x", "pred_y"]], sim[["pred_x", "pred_y"]], atol=1e-3)
    sim_metrics = json.loads((clone / "reports" / "metrics.json").read_text())["drives"]["scancontext"]
    assert metrics["drives"]["scancontext"]["recall1_5m"] == sim_metrics["recall1_5m"]
    assert (dst / "reports" / "report.md").read_text().startswith("# streetloc report: recorded drives")
    assert (dst / "reports" / "simulate" / "drives.png").is_file()
    assert not (dst / "models" / "table1" / "drives_fusion.pt").exists()  # no camera, no camera CNN

    # Read without odometry (data.kitti.odometry: none): nothing tracked, the single-frame figures only.
    from streetloc.config.params import DataParams, KittiParams
    from streetloc.pipeline.evaluate import run_evaluate_stage
    from streetloc.pipeline.track import run_track_stage
    from streetloc.tracking.bayes_filter import TrackSpec

    bare = tmp_path / "bare_raw"
    shutil.copytree(dst / "data" / "raw", bare)
    query.drop(columns=["odom_x", "odom_y", "odom_yaw"]).to_csv(bare / "query" / "poses.csv", index=False)
    out = tmp_path / "bare"
    run_track_stage(TrackSpec(**yaml.safe_load((dst / "params.yaml").read_text())["track"]), bare,
                    dst / "data" / "images", dst / "reports" / "queries", dst / "data" / "neighbours",
                    dst / "data" / "features", out / "tracked", out / "trajectories", ("lidar",))
    assert not list((out / "tracked").iterdir())
    assert sorted(p.name for p in (out / "trajectories").iterdir()) == sorted(f"{m}.tum" for m in lidar_modes)
    no_odometry = DataParams(source="kitti", kitti=KittiParams(odometry="none"))
    run_evaluate_stage(dst / "reports" / "queries", out / "tracked", out / "metrics.json",
                       out / "per_street.csv", out / "evaluate", None, data=no_odometry)
    bare_metrics = json.loads((out / "metrics.json").read_text())
    assert "drives_tracked" not in bare_metrics and bare_metrics["drives"] == metrics["drives"]
