"""Typed schema of ``params.yaml`` and its validation.

Every stage loads the whole file through :func:`load_params` before it writes
anything. A problem (unknown key, wrong type, value out of range, unknown
choice, keys that contradict each other) raises :class:`ParamsError` whose
message is one line naming the dotted key, the value given and what is
allowed; :func:`load_params_or_exit` turns that into exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import ErrorDetails

from streetloc.config.conditions import CONDITION_NAMES
from streetloc.config.variants import variant_overrides


class ParamsError(ValueError):
    """A params file that does not match the schema."""


def _require(holds: Callable[[Any], object], wording: str) -> AfterValidator:
    """A check on a parsed value; ``wording`` ends the error message."""
    def check(value: Any) -> Any:
        if not holds(value):
            raise ValueError(wording)
        return value
    return AfterValidator(check)


def _known_variant(name: str) -> str:
    variant_overrides(name)  # its ValueError names the allowed forms
    return name


Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]
# A (low, high) pair; `description` is the wording of the error for a list of another shape.
Increasing = Annotated[tuple[float, float], Field(strict=False, description="a list of 2 numbers"),
                       _require(lambda v: list(v) == sorted(v), "expected increasing values")]
Variants = Annotated[tuple[Annotated[str, AfterValidator(_known_variant)], ...],
                     Field(strict=False, description="a list of strings"),
                     _require(lambda v: len(set(v)) == len(v), "expected distinct values")]

# Yaw offsets of the turned camera-view wedges (degrees, left positive; 0 is the wedge itself).
YawOffsets = Annotated[tuple[float, ...], Field(strict=False, description="a list of numbers"),
                       _require(lambda v: len(set(v)) == len(v) and 0.0 not in v,
                                "expected distinct non-zero values"),
                       _require(lambda v: all(-30.0 <= d <= 30.0 for d in v), "expected values in [-30, 30]")]

PathText = Annotated[str, _require(lambda v: v.strip() == v != "", "expected a non-empty path")]
SequenceName = Annotated[str, _require(lambda v: v.isalnum(), "expected a sequence directory name like 00")]

SchedulerAddress = Annotated[str, _require(lambda v: v.strip() == v != "" and " " not in v,
                                           "expected a scheduler address like tcp://host:8786, or null")]


class _Section(BaseModel):
    """Frozen: stages and worker processes share params, a variant is a ``model_copy(update=...)``.
    Closed: a misspelt key would silently keep its default. Strict: ``"4"`` or ``true`` is no number,
    ``64.0`` no integer; lists are the one lax type (YAML has no tuples)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class WorldParams(_Section):
    """The procedural city (paper II-I: ~10,000 m², four streets)."""

    seed: Seed = 0
    streets: int = Field(4, ge=2, le=40)
    # Streets along x (the rest run along y); 0: half of them, rounded up. A 10 × 10
    # grid of about 1 km² is streets 20, streets_x 10, size_m 1000.
    streets_x: int = Field(0, ge=0, le=39)
    size_m: float = Field(100.0, ge=30.0, le=2000.0)
    road_width_m: float = Field(9.0, ge=5.0, le=20.0)
    sidewalk_width_m: float = Field(3.0, ge=1.5, le=8.0)
    curb_height_m: float = Field(0.15, ge=0.0, le=0.3)
    building_height_m: Increasing = (6.0, 30.0)
    buildings_per_100m: float = Field(9.0, ge=1.0, le=20.0)
    trees_per_100m: float = Field(7.0, ge=0.0, le=30.0)
    furniture_per_100m: float = Field(8.0, ge=0.0, le=40.0)
    parked_cars_per_100m: float = Field(4.0, ge=0.0, le=15.0)
    roadway_obstacles_per_100m: float = Field(6.0, ge=0.0, le=15.0)
    # Lateral positions (street frame, metres, left of the centreline positive)
    # where obstacles stand on the roadway; the drives' lines pass beside them.
    roadway_obstacle_lateral_m: Increasing = (-1.0, 2.1)
    texture_px: int = Field(128, ge=16, le=1024)


class RobotParams(_Section):
    """The 4-wheel skid-steer robot (paper II-G, Fig. 2)."""

    body_length_m: float = Field(0.8, ge=0.2, le=3.0)
    body_width_m: float = Field(0.5, ge=0.2, le=2.0)
    body_height_m: float = Field(0.2, ge=0.05, le=1.0)
    body_mass_kg: float = Field(20.0, ge=1.0, le=500.0)
    wheel_radius_m: float = Field(0.15, ge=0.03, le=0.6)
    wheel_width_m: float = Field(0.1, ge=0.02, le=0.5)
    wheel_mass_kg: float = Field(1.5, ge=0.1, le=50.0)
    wheel_friction: float = Field(1.0, ge=0.1, le=3.0)
    motor_force_nm: float = Field(60.0, ge=1.0, le=1000.0)


class LidarParams(_Section):
    """A 360° multi-beam LiDAR on a mast (default: VLP-16-like)."""

    beams: int = Field(16, ge=1, le=128)
    elevation_deg: Increasing = (-15.0, 15.0)
    azimuth_steps: int = Field(360, ge=8, le=4096)
    min_range_m: float = Field(0.1, ge=0.0, le=10.0)
    max_range_m: float = Field(30.0, ge=1.0, le=200.0)
    rate_hz: float = Field(10.0, ge=1.0, le=100.0)
    mount_height_m: float = Field(0.3, ge=0.05, le=2.0)
    num_threads: int = Field(1, ge=0, le=64)
    # Detection threshold: the weakest return is a target of this reflectivity at normal
    # incidence at max_range_m (streetloc/sensor_models/intensity.py).
    min_reflectivity: float = Field(0.05, gt=0.0, le=1.0)
    intensity_saturation_m: float = Field(5.0, gt=0.0, le=200.0)


class CameraParams(_Section):
    """A Kinect-like RGB-D camera at the robot's front."""

    width_px: int = Field(224, ge=16, le=1024)
    height_px: int = Field(224, ge=16, le=1024)
    hfov_deg: float = Field(57.0, ge=10.0, le=170.0)
    near_m: float = Field(0.05, ge=0.001, le=5.0)
    far_m: float = Field(80.0, ge=1.0, le=1000.0)
    depth_min_m: float = Field(0.4, ge=0.0, le=50.0)
    depth_max_m: float = Field(40.0, ge=0.5, le=65.0)
    mount_height_m: float = Field(0.15, ge=0.0, le=2.0)
    shadows: bool = True


class ControllerParams(_Section):
    """Braitenberg 3b avoidance blended with street-line following (II-H)."""

    cruise_speed_mps: float = Field(1.5, ge=0.1, le=5.0)
    threshold_m: float = Field(1.0, ge=0.2, le=5.0)
    avoid_gain: float = Field(40.0, ge=0.0, le=500.0)
    fade_gain: float = Field(50.0, ge=0.0, le=1000.0)
    brake_gain: float = Field(0.6, ge=0.0, le=1.0)
    line_gain_lateral: float = Field(0.8, ge=0.0, le=20.0)
    line_gain_heading: float = Field(2.0, ge=0.0, le=20.0)
    max_turn_rate_rps: float = Field(1.5, ge=0.1, le=10.0)
    control_azimuth_steps: int = Field(120, ge=8, le=3600)
    # A control return counts only when a neighbouring ray confirms it within this gap
    # (rain drops and speckle are single rays); 0 turns the check off.
    support_gap_m: float = Field(0.15, ge=0.0, le=2.0)
    # A control return counts only when its range-compensated intensity stands for a surface
    # at least this reflective (rain drops' echoes are far weaker); 0 turns the check off.
    min_obstacle_reflectivity: float = Field(0.02, ge=0.0, le=1.0)
    # Skid-steer wheels slip sideways while turning; the effective track is
    # wider than the geometric one.
    track_slip_factor: float = Field(3.0, ge=1.0, le=6.0)


class OdometryParams(_Section):
    """Wheel odometry (streetloc/sim/odometry.py): the skid-steer model and its seeded errors."""

    # The model's effective-track factor χ (calibrated like the controller's, not read from it).
    slip_factor: float = Field(3.0, ge=1.0, le=6.0)
    wheel_noise_sigma: float = Field(0.02, ge=0.0, le=0.5)  # relative, per wheel and physics step
    wheel_scale_sigma: float = Field(0.01, ge=0.0, le=0.2)  # relative, per wheel side and drive


class DriveParams(_Section):
    """One recorded drive (paper II-J)."""

    condition: Literal[CONDITION_NAMES] = "clear"
    spacing_m: float = Field(0.5, gt=0.0, le=20.0)
    phase: float = Field(0.0, ge=0.0, le=1.0)
    lateral_offset_m: float = Field(0.0, ge=-4.0, le=4.0)
    speed_scale: float = Field(1.0, ge=0.2, le=3.0)
    direction: Literal["forward", "reverse", "alternate"] = "forward"
    start_margin_m: float = Field(1.0, ge=0.0, le=20.0)
    seed: Seed = 0
    # The weather's figures where the drive sets its own (None: the condition's).
    fog_mor_m: float | None = Field(None, ge=5.0, le=10000.0)
    rain_mmh: float | None = Field(None, ge=0.0, le=200.0)
    # Sensor faults, on top of the condition (robustness sweeps).
    lidar_dropout: float = Field(0.0, ge=0.0, le=0.99)
    lidar_range_sigma_m: float = Field(0.0, ge=0.0, le=1.0)
    camera_exposure: float = Field(1.0, gt=0.0, le=10.0)
    camera_blackout: bool = False


class DrivesParams(_Section):
    """The map drive and the query drive: the query takes another line, phase, speed and direction."""

    map: DriveParams = DriveParams()
    query: DriveParams = DriveParams(phase=0.5, lateral_offset_m=1.0, speed_scale=0.9,
                                     direction="alternate", start_margin_m=1.5, seed=1)


class SimParams(_Section):
    """Physics and execution settings of the ``simulate`` stage."""

    timestep_s: float = Field(1.0 / 120.0, ge=1e-4, le=0.05)
    solver_iterations: int = Field(10, ge=1, le=200)
    workers: int = Field(2, ge=1, le=64)
    max_time_per_street_s: float = Field(400.0, ge=10.0, le=10000.0)


class ImagesParams(_Section):
    """The ``images`` stage: PCA 2.5D images, IHS fusion, depth-to-2.5D (paper II-A, II-B)."""

    axes: Literal["heading", "pca"] = "heading"
    extent_m: float = Field(20.0, ge=2.0, le=100.0)
    height_max_m: float = Field(8.0, ge=0.5, le=50.0)
    density_max: int = Field(8, ge=1, le=255)
    ground_band_m: float = Field(0.25, ge=0.02, le=2.0)
    ground_clearance_m: float = Field(0.05, ge=0.0, le=1.0)
    noise_filter: bool = True
    noise_min_radius_m: float = Field(0.5, ge=0.01, le=10.0)
    noise_spacing_factor: float = Field(6.0, ge=0.5, le=100.0)
    noise_min_close: int = Field(2, ge=1, le=8)
    noise_residual_factor: float = Field(3.0, ge=0.1, le=100.0)
    fusion_mode: Literal["replace", "blend"] = "replace"
    fusion_weight: float = Field(1.0, ge=0.0, le=1.0)
    depth_stride: int = Field(2, ge=1, le=16)
    # depth25d images: the depth image resampled at the LiDAR's beams × azimuth steps
    # (lidar_beams: like-with-like with the LiDAR map) or all of it (dense, as depth25d_dense).
    depth_sampling: Literal["dense", "lidar_beams"] = "lidar_beams"
    beam_tolerance_deg: float = Field(0.3, gt=0.0, le=5.0)  # a depth pixel's distance from a beam
    # MOR (m) of the thinned LiDAR views (lidar25d_thinned: the scan as fog of that
    # visibility would thin it); 0: none are made.
    thinned_mor_m: float = Field(40.0, ge=0.0, le=10000.0)
    # The map's camera-view wedges also cut with the camera turned by each of these yaws
    # (lidar25d_fov_yaw<offset>, lidar25d_fov_back_yaw<offset>): the camera-only database's
    # views of a place at the headings a robot on the street takes (docs/images.md).
    fov_yaw_offsets_deg: YawOffsets = (-5.0, -2.5, 2.5, 5.0)
    # DROR de-noising of every LiDAR scan before its image (Charron et al., 2018;
    # streetloc/imaging/dror.py). Off by default: the PCA noise filter already removes the isolated
    # returns there, and DROR's loss of real far returns cost the camera modes matched against
    # the map more than it gave in weather (docs/localization.md). ICP's query scans are
    # de-noised by DROR either way (streetloc/icp/registration.py: IcpSpec.dror_query).
    dror: bool = False
    dror_radius_multiplier: float = Field(3.0, gt=0.0, le=50.0)
    dror_min_neighbours: int = Field(3, ge=1, le=50)
    dror_min_radius_m: float = Field(0.04, gt=0.0, le=5.0)
    workers: int = Field(2, ge=1, le=64)


class TrainParams(_Section):
    """The ``train`` stage: the Table I CNN (paper II-K)."""

    epochs: int = Field(4, ge=1, le=1000)
    batch_size: int = Field(128, ge=1, le=4096)
    learning_rate: float = Field(3e-4, gt=0.0, le=10.0)
    momentum: float = Field(0.9, ge=0.0, le=1.0)
    labels: Literal["street", "place"] = "street"
    place_m: float = Field(10.0, ge=0.5, le=1000.0)
    seed: Seed = 0
    threads: int = Field(2, ge=1, le=64)
    split_train_fraction: float = Field(0.7, ge=0.05, le=0.95)
    split_seed: Seed = 0
    # Memory (docs/scale_and_memory.md): > 0 runs each training step's convolution blocks this many
    # images at a time, batch norm still over the whole mini-batch (streetloc/cnn/microbatch.py:
    # the same step to float rounding, slower); 0 the whole mini-batch at once.
    micro_batch: int = Field(0, ge=0, le=4096)
    # Read the training images a mini-batch at a time from a scratch file instead of holding
    # the drive's images in memory (same bits).
    stream_images: bool = False


class RetrievalParams(_Section):
    """The ``train_retrieval`` stage: the place descriptor trained for retrieval by metric learning
    on the map drive (streetloc/cnn/retrieval.py)."""

    dim: int = Field(256, ge=8, le=4096)
    epochs: int = Field(3, ge=1, le=1000)
    batch_size: int = Field(96, ge=6, le=4096)  # anchors, positives and hard negatives, a third each
    optimizer: Literal["adam", "sgd"] = "adam"
    learning_rate: float = Field(0.001, gt=0.0, le=10.0)
    momentum: float = Field(0.9, ge=0.0, le=1.0)  # sgd only
    schedule: Literal["constant", "cosine"] = "cosine"  # cosine: decayed to 0 along the steps
    margin: float = Field(0.3, gt=0.0, le=2.0)
    positive_m: float = Field(5.0, gt=0.0, le=1000.0)
    negative_m: float = Field(7.0, gt=0.0, le=1000.0)
    shift_px: int = Field(6, ge=0, le=100)
    hard_negatives: bool = True
    mining: Literal["hardest", "all"] = "hardest"
    seed: Seed = 0


class LocalizeParams(_Section):
    """CNN features + K-NN (paper II-D, eq. 8): the ``localize`` stages embed, search and register
    (every key but ``k``), the ``vote`` stages vote (``k``)."""

    feature_layer: Literal["pool2", "fc"] = "pool2"
    # The K of the K-NN vote (eq. 8), read by the ``vote`` stages alone ...
    k: int = Field(1, ge=1, le=100)
    # ... from the nearest database views the search keeps per query: a change of k up to this
    # many searches, embeds and registers nothing again (docs/experiments.md).
    candidates: int = Field(10, ge=1, le=100)
    rotate_database: bool = True
    # The `lidar` database also holds each map view thinned as fog thins it
    # (images.thinned_mor_m), so that a query in fog finds its place.
    thinned_views: bool = True
    pca_dims: int = Field(128, ge=0, le=6272)
    batch_size: int = Field(16, ge=1, le=4096)
    # The K-NN search structure (streetloc/place/knn.py): brute force is the exact reference.
    index: Literal["brute", "kdtree", "hnsw"] = "brute"
    hnsw_m: int = Field(32, ge=4, le=128)
    hnsw_ef_construction: int = Field(80, ge=8, le=1024)
    hnsw_ef_search: int = Field(64, ge=1, le=4096)
    # Memory (docs/scale_and_memory.md): true returns freed memory to the system at once, for a
    # smaller peak (a city's features; slower feature extraction); false keeps glibc's default.
    low_memory: bool = False
    # Nearest database views (and distances) kept per query for the track stage. 1: the
    # filter's observation is "this view", the best measured (docs/tracking.md).
    track_neighbours: int = Field(1, ge=1, le=10000)
    # Threads registering the ICP modes' queries at once (the tables do not depend on it).
    icp_threads: int = Field(2, ge=1, le=256)


class TrackParams(_Section):
    """The ``track`` stage: a Bayes filter over the map's views along each query drive."""

    motion_sigma_m: float = Field(0.25, ge=0.0, le=20.0)  # along-street spread per update
    motion_sigma_per_m: float = Field(0.1, ge=0.0, le=5.0)  # plus this per metre of odometry
    kidnap_probability: float = Field(0.005, ge=0.0, le=0.5)  # mass spread uniformly per update
    temperature: float = Field(0.8, gt=0.0, le=100.0)  # likelihood exp(-z / T), z the normalised distance
    estimate: Literal["mode", "mean"] = "mean"
    mean_window_m: float = Field(2.0, ge=0.0, le=50.0)  # mean: over the mode's views this close
    # ICP modes: a frame without a kept registration takes the last kept one carried on by the
    # odometry, for at most this many metres (0: off).
    icp_hold_m: float = Field(10.0, ge=0.0, le=100.0)
    # ICP modes: each frame registered from the odometry's prediction of the last kept pose;
    # kept when it moved the prediction at most this far (0: off; streetloc/tracking/icp_follow.py) ...
    icp_follow_step_m: float = Field(0.5, ge=0.0, le=5.0)
    # ... until it has disagreed with the filter's estimate for this many metres driven.
    icp_relocalize_m: float = Field(5.0, gt=0.0, le=100.0)
    # Threads tracking the ICP modes' segments (street drives) at once (the tables do not depend on it).
    icp_threads: int = Field(2, ge=1, le=256)


class RobustnessParams(_Section):
    """Query-drive variants, each recorded and localized by stages of its own (``record_variant@<v>``,
    ``localize_variant@<v>``; names: see streetloc/config/variants.py)."""

    variants: Variants = ("rain", "fog", "dusk", "night", "fog_mor50", "fog_mor30", "fog_mor20",
                          "rain_5mmh", "rain_25mmh", "rain_50mmh", "dropout_10", "dropout_25", "dropout_50",
                          "noise_2cm", "noise_5cm", "noise_10cm", "exposure_x0.25", "exposure_x0.5",
                          "exposure_x2", "blackout")


class KittiParams(_Section):
    """A recorded KITTI odometry dataset read as the map and query drives (``data.source: kitti``;
    streetloc/datasets/kitti_source.py, docs/recorded_drives.md)."""

    root: PathText = "data/kitti"     # holds sequences/<NN>/ (poses.txt in it, or the benchmark's poses/)
    map: SequenceName = "00"
    query: SequenceName = "00"        # the map's sequence: one sequence, its later revisits the queries
    # One sequence: its first map_frames frames are the map (0: the first half), the queries
    # those at least revisit_gap_s after the map's last frame with a map frame within revisit_m.
    map_frames: int = Field(0, ge=0, le=10**7)
    revisit_gap_s: float = Field(30.0, ge=0.0, le=10**6)
    revisit_m: float = Field(5.0, gt=0.0, le=1000.0)
    map_spacing_m: float = Field(1.0, ge=0.0, le=100.0)  # map frames kept one per this many metres (0: all)
    odometry: Literal["none", "kiss-icp"] = "kiss-icp"   # the queries' odometry (none: nothing tracked)
    voxel_size_m: float = Field(1.0, gt=0.0, le=10.0)    # KISS-ICP's voxel size
    # The LiDAR (default: KITTI's Velodyne HDL-64E): its beams spread evenly over the elevations,
    # its mount above the ground under it, its range.
    beams: int = Field(64, ge=1, le=256)
    elevation_deg: Increasing = (-24.9, 2.0)
    azimuth_steps: int = Field(2083, ge=8, le=100000)
    min_range_m: float = Field(2.5, ge=0.0, le=10.0)
    max_range_m: float = Field(120.0, ge=1.0, le=500.0)
    mount_height_m: float = Field(1.73, gt=0.0, le=10.0)


class DataParams(_Section):
    """Where the drives come from: the simulator (``simulate``) or a recorded KITTI dataset."""

    source: Literal["simulate", "kitti"] = "simulate"
    kitti: KittiParams = KittiParams()

    @property
    def tracked(self) -> bool:
        """Whether the query drive has odometry, so that the track stage tracks it."""
        return self.source == "simulate" or self.kitti.odometry != "none"

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors the drives hold: KITTI has no depth camera, so only its LiDAR is read."""
        return ("lidar", "camera") if self.source == "simulate" else ("lidar",)


class ExecutorParams(_Section):
    """Where the stages' independent tasks run (streetloc/core/executor.py); no output depends on it."""

    # processes: local spawned processes, as many as each stage's own workers param says;
    # dask: a Dask distributed cluster's workers.
    backend: Literal["processes", "dask"] = "processes"
    # dask only. None: a local cluster of `workers` processes started in the stage; else the
    # scheduler address of a running cluster (tcp://host:8786), whose workers must see the
    # stage's files at the same paths and import the same streetloc source.
    address: SchedulerAddress | None = None
    workers: int = Field(2, ge=1, le=256)  # processes of the local cluster (address null)


class SimulationParams(_Section):
    """The sections the simulation reads: the ``simulate`` stage's DVC params, what its
    library functions receive instead of the whole file."""

    world: WorldParams = WorldParams()
    robot: RobotParams = RobotParams()
    lidar: LidarParams = LidarParams()
    camera: CameraParams = CameraParams()
    controller: ControllerParams = ControllerParams()
    drives: DrivesParams = DrivesParams()
    sim: SimParams = SimParams()
    odometry: OdometryParams = OdometryParams()


class Params(_Section):
    """The whole of ``params.yaml``, one section per key."""

    data: DataParams = DataParams()
    world: WorldParams = WorldParams()
    robot: RobotParams = RobotParams()
    lidar: LidarParams = LidarParams()
    camera: CameraParams = CameraParams()
    controller: ControllerParams = ControllerParams()
    drives: DrivesParams = DrivesParams()
    sim: SimParams = SimParams()
    odometry: OdometryParams = OdometryParams()
    images: ImagesParams = ImagesParams()
    train: TrainParams = TrainParams()
    retrieval: RetrievalParams = RetrievalParams()
    localize: LocalizeParams = LocalizeParams()
    track: TrackParams = TrackParams()
    robustness: RobustnessParams = RobustnessParams()
    executor: ExecutorParams = ExecutorParams()

    @property
    def simulation(self) -> SimulationParams:
        return SimulationParams(world=self.world, robot=self.robot, lidar=self.lidar, camera=self.camera,
                                controller=self.controller, drives=self.drives, sim=self.sim,
                                odometry=self.odometry)

    @model_validator(mode="after")
    def _check_consistency(self) -> Params:
        """Rules across keys; they run once every key is valid on its own."""
        w, c, lidar = self.world, self.camera, self.lidar
        self._check_source()
        if self.retrieval.negative_m < self.retrieval.positive_m:
            raise ParamsError(f"retrieval.negative_m: got {self.retrieval.negative_m}, expected at least "
                              f"retrieval.positive_m ({self.retrieval.positive_m})")
        if w.streets_x >= w.streets:
            raise ParamsError(f"world.streets_x: got {w.streets_x}, expected 0 (half) or fewer than "
                              f"world.streets ({w.streets})")
        n_x = w.streets_x or -(-w.streets // 2)
        block = w.size_m / (max(n_x, w.streets - n_x) + 1) - w.road_width_m - 2 * w.sidewalk_width_m
        if block < 2.0:
            raise ParamsError(f"world.size_m: got {w.size_m}, too small for {n_x} × {w.streets - n_x} "
                              f"streets: blocks of {block:.1f} m between the sidewalks, at least 2 m allowed")
        if self.localize.k > self.localize.candidates:
            raise ParamsError(f"localize.k: got {self.localize.k}, at most localize.candidates "
                              f"({self.localize.candidates}), the nearest views the search keeps")
        if self.localize.thinned_views and self.images.thinned_mor_m <= 0:
            raise ParamsError("localize.thinned_views: got true, needs the thinned images: "
                              f"images.thinned_mor_m > 0 (got {self.images.thinned_mor_m})")
        if c.depth_min_m >= c.depth_max_m:
            raise ParamsError(f"camera.depth_min_m: got {c.depth_min_m}, must be below camera.depth_max_m "
                              f"({c.depth_max_m})")
        if c.near_m >= c.far_m or c.depth_max_m > c.far_m:
            raise ParamsError(f"camera.far_m: got {c.far_m}, must exceed camera.near_m ({c.near_m}) and "
                              f"camera.depth_max_m ({c.depth_max_m})")
        if lidar.min_range_m >= lidar.max_range_m:
            raise ParamsError(f"lidar.min_range_m: got {lidar.min_range_m}, must be below "
                              f"lidar.max_range_m ({lidar.max_range_m})")
        if lidar.beams * lidar.azimuth_steps > 16383:
            raise ParamsError(f"lidar.beams: got {lidar.beams}, beams × azimuth_steps "
                              f"({lidar.azimuth_steps}) must be ≤ 16383 (one rayTestBatch call)")
        if any(abs(side) > w.road_width_m / 2 - 0.5 for side in w.roadway_obstacle_lateral_m):
            raise ParamsError(f"world.roadway_obstacle_lateral_m: got {list(w.roadway_obstacle_lateral_m)}, "
                              f"must lie inside the roadway, |value| ≤ {w.road_width_m / 2 - 0.5}")
        for name, d in (("map", self.drives.map), ("query", self.drives.query)):
            if abs(d.lateral_offset_m) > w.road_width_m / 2 - 1.0:
                raise ParamsError(f"drives.{name}.lateral_offset_m: got {d.lateral_offset_m}, must keep "
                                  f"the robot on the roadway, |value| ≤ {w.road_width_m / 2 - 1.0}")
        return self


    def _check_source(self) -> None:
        """A recorded source has no simulator to record variants, no fog-thinned scans and no
        streets: the keys that need them must say so."""
        if self.data.source == "simulate":
            if not self.robustness.variants:
                raise ParamsError("robustness.variants: got [], expected a non-empty list of strings "
                                  "(an empty list only with data.source: kitti)")
            return
        k = self.data.kitti
        rules = ((self.robustness.variants, "robustness.variants", "[] (no simulator to record them)"),
                 (self.images.thinned_mor_m > 0, "images.thinned_mor_m", "0 (no fog-thinned scans)"),
                 (self.localize.thinned_views, "localize.thinned_views", "false (no fog-thinned scans)"),
                 (self.train.labels == "street", "train.labels", "place (no streets in the data)"))
        for wrong, key, allowed in rules:
            if wrong:
                raise ParamsError(f"{key}: with data.source kitti, expected {allowed}")
        if k.elevation_deg[0] >= k.elevation_deg[1] and k.beams > 1:
            raise ParamsError(f"data.kitti.elevation_deg: got {list(k.elevation_deg)}, expected two "
                              "increasing values for several beams")
        if k.min_range_m >= k.max_range_m:
            raise ParamsError(f"data.kitti.min_range_m: got {k.min_range_m}, must be below "
                              f"data.kitti.max_range_m ({k.max_range_m})")


_TYPE_WORDS = {"int_type": "an integer", "float_type": "a number", "bool_type": "true/false",
               "string_type": "a string", "model_type": "a mapping of keys"}


def _section(keys: tuple[str | int, ...]) -> type[BaseModel]:
    """The section that the keys lead to; none: the top level."""
    section: type[BaseModel] = Params
    for key in keys:
        section = section.model_fields[str(key)].annotation
    return section


def _dotted(loc: tuple[str | int, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")


def _one_line(err: ErrorDetails) -> str:
    """pydantic's error as ``<dotted key>: got <value>, <rule>``, in the words of the schema."""
    kind, ctx = err["type"], err.get("ctx", {})
    if isinstance(ctx.get("error"), ParamsError):  # a cross-key rule: its message is complete
        return str(ctx["error"])
    loc = err["loc"][:-1] if kind == "missing" else err["loc"]  # a pair too short: name the pair
    if kind in ("extra_forbidden", "invalid_key"):  # invalid_key: not a string (YAML's `1:` or `yes:`)
        parent, name = _dotted(loc[:-1]), loc[-1] if kind == "extra_forbidden" else err["input"]
        given = f" (got {err['input']!r})" if kind == "extra_forbidden" else ""
        return (f"{parent + '.' if parent else ''}{name}: unknown key{given}, allowed keys under "
                f"'{parent or 'top level'}': {', '.join(_section(loc[:-1]).model_fields)}")
    keys = tuple(p for p in loc if isinstance(p, str))  # a list item: its list's field
    info = _section(keys[:-1]).model_fields[keys[-1]] if keys else None
    if kind in ("greater_than", "greater_than_equal", "less_than_equal") and info is not None:
        bounds = {k: getattr(m, k) for m in info.metadata for k in ("gt", "ge", "le") if hasattr(m, k)}
        left = "(" if "gt" in bounds else "["
        rule = f"allowed range {left}{bounds.get('gt', bounds.get('ge'))}, {bounds.get('le')}]"
    elif kind == "literal_error" and info is not None:
        rule = f"expected one of {', '.join(get_args(info.annotation))}"
    elif kind in ("missing", "too_short", "too_long", "tuple_type") and info is not None:
        rule = f"expected {info.description}"
    elif kind == "value_error":
        rule = str(ctx["error"])
    else:
        rule = f"expected {_TYPE_WORDS[kind]}" if kind in _TYPE_WORDS else err["msg"]
    return f"{_dotted(loc) or 'params'}: got {err['input']!r}, {rule}"


def params_from_dict(data: dict[str, Any] | None) -> Params:
    """Validate a parsed params mapping (None: all defaults) and return the typed :class:`Params`."""
    try:
        return Params.model_validate({} if data is None else data)
    except ValidationError as exc:
        raise ParamsError(_one_line(exc.errors(include_url=False)[0])) from None


def load_params(path: str | Path = "params.yaml") -> Params:
    """Read and validate a params file; raises :class:`ParamsError`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    return params_from_dict(data)


def load_params_or_exit(path: str | Path = "params.yaml") -> Params:
    """Stage entry point: one-line error and exit code 2 on a bad params file."""
    try:
        return load_params(path)
    except ParamsError as exc:
        print(f"params error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def params_to_dict(params: BaseModel) -> dict[str, Any]:
    """Plain-YAML view of params or a section (tuples become lists), as stored outputs record it."""
    return params.model_dump(mode="json")
