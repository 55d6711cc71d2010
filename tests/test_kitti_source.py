"""A recorded KITTI dataset in place of the simulator (``data.source: kitti``): the database
spacing and the revisit queries on hand-made paths, the params that a recorded source rules
out, the LiDAR-only modes, place labels and metrics without streets, and the drives read
from a small KITTI sequence with every malformed input named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from streetloc.config.params import KittiParams, ParamsError, params_from_dict
from streetloc.core.io import InputError, read_pcd_with_intensity, write_pcd
from streetloc.core.protocols import NO_STREET, labels_for
from streetloc.datasets.export_kitti import export_kitti
from streetloc.datasets.kitti import read_kitti_sequence
from streetloc.datasets.kitti_source import read_kitti_drives, revisit_queries, spaced_rows
from streetloc.evaluation.tables import STREET_METRICS, table_metrics
from streetloc.imaging.kinds import drive_kinds
from streetloc.place.modes import MODES, modes_for_sensors
from tests.conftest import params_with

KITTI_OK = {"robustness.variants": [], "images.thinned_mor_m": 0.0, "localize.thinned_views": False,
            "train.labels": "place"}


def _kitti_params(**overrides) -> dict:
    data = params_with("data.source", "kitti")
    for key, value in {**KITTI_OK, **overrides}.items():
        *path, last = key.split(".")
        node = data
        for k in path:
            node = node[k]
        node[last] = value
    return data


def test_the_database_keeps_one_frame_per_spacing():
    xy = np.column_stack([np.array([0.0, 0.3, 0.6, 1.0, 1.1, 2.5, 2.6, 4.0]), np.zeros(8)])
    np.testing.assert_array_equal(spaced_rows(xy, 1.0), [0, 3, 5, 7])
    np.testing.assert_array_equal(spaced_rows(xy, 0.0), np.arange(8))


def test_revisit_queries_come_after_the_gap_and_have_a_database_frame_near():
    # Out along x (the database: rows 0-9), then back 3 m to the side (rows 10-19) and on 20 m away.
    xy = np.vstack([np.column_stack([np.arange(10.0), np.zeros(10)]),
                    np.column_stack([np.arange(9.0, -1.0, -1.0), np.full(10, 3.0)]),
                    np.column_stack([np.arange(10.0), np.full(10, 20.0)])])
    times = np.arange(30.0)
    q = revisit_queries(xy, times, np.arange(10), 10, gap_s=2.0, revisit_m=5.0)
    np.testing.assert_array_equal(q, np.arange(11, 20))  # row 10 is 1 s after row 9; rows 20+ are 20 m off
    assert len(revisit_queries(xy, times, np.arange(10), 10, gap_s=2.0, revisit_m=2.0)) == 0


@pytest.mark.parametrize(("key", "value", "wording"), [
    ("robustness.variants", ["fog"], "robustness.variants: with data.source kitti, expected []"),
    ("images.thinned_mor_m", 40.0, "images.thinned_mor_m: with data.source kitti, expected 0"),
    ("localize.thinned_views", True, "localize.thinned_views: with data.source kitti, expected false"),
    ("train.labels", "street", "train.labels: with data.source kitti, expected place (no streets"),
    ("data.kitti.max_range_m", 2.0, "data.kitti.min_range_m: got 2.5, must be below"),
])
def test_a_recorded_source_rules_out_what_it_cannot_have(key: str, value, wording: str):
    params_from_dict(_kitti_params())  # the rules hold with these four
    with pytest.raises(ParamsError) as err:
        params_from_dict(_kitti_params(**{key: value}))
    assert str(err.value).startswith(wording), str(err.value)


def test_without_a_camera_only_the_lidar_modes_and_images_remain():
    modes = modes_for_sensors(("lidar",))
    assert set(modes) == {"lidar", "lidar_retrieval", "lidar_retrieval_icp", "lidar_retrieval_rerank",
                          "lidar_union_rerank",
                          "scancontext", "lidar_icp", "pixels", "oracle"}
    assert modes_for_sensors(("lidar", "camera")) == tuple(MODES)
    images = params_from_dict(None).images
    assert drive_kinds("map", images, ("lidar",)) == ("lidar25d", "lidar25d_thinned")
    assert "depth25d" in drive_kinds("query", images)


def test_places_without_streets_are_squares_of_the_ground():
    rows = pd.DataFrame({"street": [NO_STREET] * 4, "x": [0.5, 9.9, 10.1, -0.1], "y": [1.0, 2.0, 3.0, 4.0],
                         "s_m": [0.0, 1.0, 2.0, 3.0]})
    assert labels_for(rows, "place", 10.0).tolist() == ["0:0", "0:0", "1:0", "-1:0"]
    rows["street"] = [1, 1, 2, 2]  # streets: a street and a segment along it, as before
    assert labels_for(rows, "place", 10.0).tolist() == ["1:0", "1:0", "2:0", "2:0"]


def _table(true_street: list[int]) -> pd.DataFrame:
    n = len(true_street)
    return pd.DataFrame({"pred_x": np.arange(n, dtype=float), "pred_y": 0.0, "true_x": np.arange(n) + 1.0,
                         "true_y": 0.0, "true_street": true_street, "pred_street": true_street,
                         "top1_true_distance_m": 1.0,
                         **{f"vote_street_{s}": 1.0 for s in sorted(set(true_street))}})


def test_metrics_without_streets_report_no_street_figures():
    none = table_metrics(_table([NO_STREET] * 3))
    assert not set(STREET_METRICS) & set(none)
    assert none["med_m"] == 1.0 and none["recall1_5m"] == 1.0
    assert set(STREET_METRICS) <= set(table_metrics(_table([1, 1, 2])))


SENSORS = {"camera": {"intrinsics": {"width": 64, "height": 64, "fx": 60.0, "fy": 60.0, "cx": 32.0,
                                     "cy": 31.0},
                      "mount_xyz_base": [0.43, 0.0, 0.25]},
           "lidar": {"mount_xyz_base": [0.0, 0.0, 0.4]}}


def _drive(root: Path, name: str, xs: np.ndarray, y: float, t0: float) -> Path:
    """A hand-made drive along x at ``y``: a frame per entry of ``xs``, each scan a few points."""
    d = root / name
    (d / "lidar").mkdir(parents=True)
    pd.DataFrame({"frame": np.arange(len(xs)), "time_s": t0 + np.arange(len(xs)), "x": xs, "y": y,
                  "z": 0.15, "qx": 0.0, "qy": 0.0, "qz": 0.0, "qw": 1.0, "segment": 0}
                 ).to_csv(d / "poses.csv", index=False)
    (d / "sensors.json").write_text(json.dumps(SENSORS))
    rng = np.random.default_rng(len(xs))
    for i in range(len(xs)):
        write_pcd(d / "lidar" / f"{i:06d}.pcd", rng.uniform(-20, 20, (40, 3)), rng.integers(0, 256, 40))
    return d


def test_one_sequence_splits_into_a_map_and_its_revisits(tmp_path: Path):
    out_and_back = [_drive(tmp_path, "out", np.arange(0.0, 20.0, 0.5), 0.0, 0.0),
                    _drive(tmp_path, "back", np.arange(0.0, 20.0, 2.0), 1.0, 0.0)]
    export_kitti(out_and_back, tmp_path / "kitti" / "sequences" / "07")
    k = KittiParams(root=str(tmp_path / "kitti"), map="07", query="07", map_frames=40, revisit_gap_s=5.0,
                    map_spacing_m=0.9, odometry="none", mount_height_m=0.55)
    tables = read_kitti_drives(k, tmp_path / "raw")
    db, q = tables["map"], tables["query"]
    np.testing.assert_allclose(db["x"], np.arange(0.0, 20.0, 1.0), atol=1e-6)  # every other 0.5 m frame
    np.testing.assert_array_equal(db["source_frame"], np.arange(0, 40, 2))
    # The second drive starts 1 s after the first ends: its first four frames are within the gap.
    np.testing.assert_array_equal(q["source_frame"], np.arange(44, 50))
    np.testing.assert_allclose(q["y"], 1.0, atol=1e-6)
    assert (q["street"] == NO_STREET).all() and (q["condition"] == "recorded").all()
    np.testing.assert_allclose(q["s_m"], np.arange(6) * 2.0, atol=1e-6)
    points, _ = read_pcd_with_intensity(tmp_path / "raw" / "query" / "lidar" / "000000.pcd")
    source = read_kitti_sequence(tmp_path / "kitti" / "sequences" / "07").scans[44]
    np.testing.assert_array_equal(points, np.fromfile(source, "<f4").reshape(-1, 4)[:, :3])
    sensors = json.loads((tmp_path / "raw" / "map" / "sensors.json").read_text())
    assert "camera" not in sensors and len(sensors["lidar"]["elevation_deg"]) == 64
    assert sensors["lidar"]["mount_xyz_base"] == [0.0, 0.0, 0.55]


def test_a_missing_dataset_or_a_split_without_queries_is_named(tmp_path: Path):
    with pytest.raises(InputError, match=r"sequences: missing \(data.kitti.root"):
        read_kitti_drives(KittiParams(root=str(tmp_path / "nothing")), tmp_path / "raw")
    export_kitti(_drive(tmp_path, "d", np.arange(0.0, 10.0, 1.0), 0.0, 0.0),
                 tmp_path / "k" / "sequences" / "00")
    with pytest.raises(InputError, match="revisits it"):  # one drive out: no frame comes back
        read_kitti_drives(KittiParams(root=str(tmp_path / "k"), odometry="none"), tmp_path / "raw")
    (tmp_path / "k" / "sequences" / "00" / "calib.txt").unlink()
    with pytest.raises(InputError, match="calib.txt: missing"):
        read_kitti_drives(KittiParams(root=str(tmp_path / "k"), odometry="none"), tmp_path / "raw")
    assert not (tmp_path / "raw").exists()


def test_a_sequence_without_an_origin_is_read_in_its_first_lidar_frame(tmp_path: Path):
    """KITTI's own poses are the left camera's (y down); the pipeline's ground plane is x-y."""
    seq = tmp_path / "sequences" / "00"
    export_kitti(_drive(tmp_path, "d", np.arange(0.0, 5.0, 1.0), 0.0, 0.0), seq)
    (seq / "origin.txt").unlink()
    poses = read_kitti_sequence(seq).lidar_poses()
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-9)
    np.testing.assert_allclose(poses[:, :3, 3], np.column_stack([np.arange(5.0), np.zeros(5), np.zeros(5)]),
                               atol=1e-9)


def test_a_gap_in_a_map_without_streets_ends_the_filters_run():
    """A recorded map is one "street": the filter's motion must not carry belief across a gap
    (two drives written as one sequence, or a dropout) as if the frames were neighbours."""
    from streetloc.tracking.bayes_filter import MapViews

    s = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 20.0, 21.0, 22.0, 23.0, 24.0])
    poses = pd.DataFrame({"frame": np.arange(10), "x": s, "y": 0.0, "yaw": 0.0, "street": NO_STREET,
                          "s_m": s})
    assert MapViews.from_poses(poses).runs == ((0, 5, 1.0), (5, 10, 1.0))
    poses["street"] = [1] * 5 + [2] * 5  # streets cut it there already
    assert MapViews.from_poses(poses).runs == ((0, 5, 1.0), (5, 10, 1.0))
