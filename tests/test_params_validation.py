"""Every section of params.yaml rejects bad values with one line naming the key, the value
and what is allowed; every stage exits 2 on them and writes nothing."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from streetloc.config.params import ParamsError, params_from_dict
from tests.conftest import ROOT, params_with

# (dotted key to set, bad value, fragment of the expected message: the allowed values or rule)
BAD_PARAMS = [
    ("world.seed", -1, "allowed range [0,"),
    ("world.streets", 1, "allowed range [2,"),
    ("world.streets", "four", "expected an integer"),
    ("world.streets_x", 4, "fewer than world.streets"),
    ("world.size_m", 10.0, "allowed range [30.0,"),
    ("world.building_height_m", [30.0, 6.0], "expected increasing values"),
    ("world.building_height_m", [6.0], "expected a list of 2 numbers"),
    ("world.texture_px", 64.5, "expected an integer"),
    ("world.roadway_obstacle_lateral_m", [-9.0, 2.0], "inside the roadway"),
    ("world.colour", "red", "unknown key"),
    ("images.fov_yaw_offsets_deg", [0.0, 5.0], "expected distinct non-zero values"),
    ("images.fov_yaw_offsets_deg", [45.0], "expected values in [-30, 30]"),
    ("images.fov_yaw_offsets_deg", 5.0, "expected a list of numbers"),
    ("robot.body_mass_kg", 0.0, "allowed range [1.0,"),
    ("robot.wheel_radius_m", "big", "expected a number"),
    ("robot.motor_force_nm", -1.0, "allowed range [1.0,"),
    ("lidar.beams", 0, "allowed range [1,"),
    ("lidar.azimuth_steps", 5000, "allowed range [8, 4096]"),
    ("lidar.min_range_m", 12.0, "allowed range [0.0, 10.0]"),
    ("lidar.max_range_m", True, "expected a number"),
    ("lidar.elevation_deg", [15.0, -15.0], "expected increasing values"),
    ("camera.width_px", 8, "allowed range [16,"),
    ("camera.hfov_deg", 180.0, "allowed range [10.0, 170.0]"),
    ("camera.depth_min_m", 45.0, "below camera.depth_max_m"),
    ("camera.far_m", 30.0, "must exceed camera.near_m (0.05) and camera.depth_max_m (40.0)"),
    ("camera.shadows", "yes", "expected true/false"),
    ("controller.threshold_m", 0.1, "allowed range [0.2,"),
    ("controller.control_azimuth_steps", 4, "allowed range [8,"),
    ("controller.support_gap_m", -0.1, "allowed range [0.0,"),
    ("controller.min_obstacle_reflectivity", 1.5, "allowed range [0.0,"),
    ("controller.brake_gain", 2.0, "allowed range [0.0, 1.0]"),
    ("drives.map.condition", "snow", "expected one of clear, rain, fog, dusk, night"),
    ("drives.query.direction", "sideways", "expected one of forward, reverse, alternate"),
    ("drives.map.spacing_m", 0.0, "allowed range (0.0,"),
    ("drives.query.lateral_offset_m", 3.9, "keep the robot on the roadway"),
    ("drives.map.lidar_dropout", 1.0, "allowed range [0.0, 0.99]"),
    ("drives.query.camera_exposure", 0.0, "allowed range (0.0,"),
    ("drives.map.weather", "clear", "unknown key"),
    ("drives.both", {}, "unknown key"),
    ("sim.timestep_s", 0.5, "allowed range"),
    ("sim.workers", 0, "allowed range [1,"),
    ("images.axes", "xyz", "expected one of heading, pca"),
    ("images.extent_m", 1.0, "allowed range [2.0,"),
    ("images.density_max", 0, "allowed range [1,"),
    ("images.fusion_mode", "mix", "expected one of replace, blend"),
    ("images.depth_stride", 0, "allowed range [1,"),
    ("train.epochs", 0, "allowed range [1,"),
    ("retrieval.negative_m", 3.0, "expected at least retrieval.positive_m"),
    ("retrieval.batch_size", 4, "allowed range [6,"),
    ("retrieval.hard_negatives", "often", "expected true/false"),
    ("retrieval.schedule", "linear", "expected one of constant, cosine"),
    ("train.labels", "city", "expected one of street, place"),
    ("train.split_train_fraction", 1.0, "allowed range [0.05, 0.95]"),
    ("train.learning_rate", 0.0, "allowed range (0.0,"),
    ("train.micro_batch", -1, "allowed range [0, 4096]"),
    ("train.stream_images", "maybe", "expected true/false"),
    ("localize.feature_layer", "conv1", "expected one of pool2, fc"),
    ("localize.k", 0, "allowed range [1,"),
    ("localize.pca_dims", -1, "allowed range [0,"),
    ("localize.index", "annoy", "expected one of brute, kdtree, hnsw"),
    ("localize.hnsw_ef_search", 0, "allowed range [1,"),
    ("localize.track_neighbours", 0, "allowed range [1,"),
    ("localize.low_memory", "sometimes", "expected true/false"),
    ("track.icp_hold_m", -1.0, "allowed range [0.0,"),
    ("track.icp_follow_step_m", 9.0, "allowed range [0.0, 5.0]"),
    ("track.icp_relocalize_m", 0.0, "allowed range (0.0,"),
    ("odometry.wheel_noise_sigma", -0.1, "allowed range [0.0,"),
    ("odometry.slip_factor", 0.5, "allowed range [1.0,"),
    ("images.depth_sampling", "sparse", "expected one of dense, lidar_beams"),
    ("images.beam_tolerance_deg", 0.0, "allowed range (0.0,"),
    ("track.temperature", 0.0, "allowed range (0.0,"),
    ("track.estimate", "median", "expected one of mode, mean"),
    ("track.kidnap_probability", 0.9, "allowed range [0.0, 0.5]"),
    ("track.window", 3, "unknown key"),
    ("robustness.variants", ["snowstorm"], "unknown variant 'snowstorm'"),
    ("robustness.variants", [], "expected a non-empty list of strings"),
    ("robustness.variants", ["fog", "fog"], "expected distinct values"),
    ("data.source", "carla", "expected one of simulate, kitti"),
    ("data.kitti.map", "../00", "expected a sequence directory name like 00"),
    ("data.kitti.odometry", "gps", "expected one of none, kiss-icp"),
    ("data.kitti.revisit_m", 0.0, "allowed range (0.0, 1000.0]"),
    ("executor.backend", "ray", "expected one of processes, dask"),
    ("executor.address", "", "expected a scheduler address like tcp://host:8786, or null"),
    ("executor.address", 8786, "expected a string"),
    ("executor.workers", 0, "allowed range [1, 256]"),
    ("executor.threads", 1, "unknown key"),
    ("world", 3, "expected a mapping of keys"),
    ("weather", {"rain": True}, "unknown key"),
]


def test_at_least_thirty_bad_params_across_every_section():
    sections = {key.split(".")[0] for key, _, _ in BAD_PARAMS}
    assert len(BAD_PARAMS) >= 30
    assert set(yaml.safe_load((ROOT / "params.yaml").read_text())) <= sections


@pytest.mark.parametrize("key,value,allowed", BAD_PARAMS,
                         ids=[f"{k}={v!r}" for k, v, _ in BAD_PARAMS])
def test_bad_param_is_one_line_naming_key_value_and_allowed(key, value, allowed):
    with pytest.raises(ParamsError) as err:
        params_from_dict(params_with(key, value))
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(key)
    assert allowed in msg
    if isinstance(value, list) and "]: " in msg:  # a list item is named by its index
        assert any(f"got {v!r}" in msg for v in value)
    elif not isinstance(value, dict):
        assert f"got {value!r}" in msg


STAGES = ["simulate", "images", "train", "localize", "vote", "track", "evaluate", "record_variant",
          "localize_variant", "track_variant", "robustness_summary", "report"]


@pytest.mark.parametrize("stage", STAGES)
def test_every_stage_exits_2_on_bad_params_and_writes_nothing(tmp_path: Path, stage):
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params_with("camera.depth_min_m", 45.0)))
    args = [sys.executable, str(ROOT / "stages" / f"{stage}.py")]
    proc = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "camera.depth_min_m: got 45.0" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]
