"""Typed schema of ``params.yaml`` and its validation.

Every stage loads the whole file through :func:`load_params` before it writes
anything. A problem (unknown key, wrong type, value out of range, unknown
choice) raises :class:`ParamsError` whose message is one line naming the dotted
key and what is allowed; :func:`load_params_or_exit` turns that into exit
code 2.
"""

from __future__ import annotations

import dataclasses
import sys
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from streetloc.conditions import CONDITION_NAMES


class ParamsError(ValueError):
    """A params file that does not match the schema."""


def _num(default: float, lo: float | None = None, hi: float | None = None, *,
         lo_open: bool = False) -> Any:
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open})


def _choice(default: str, choices: tuple[str, ...]) -> Any:
    return field(default=default, metadata={"choices": choices})


@dataclass(frozen=True)
class WorldParams:
    """The procedural city (paper II-I: ~10,000 m², four streets)."""

    seed: int = _num(0, 0, 2**31 - 1)
    streets: int = _num(4, 2, 40)
    # Streets along x (the rest run along y); 0: half of them, rounded up. A 10 × 10
    # grid of about 1 km² is streets 20, streets_x 10, size_m 1000.
    streets_x: int = _num(0, 0, 39)
    size_m: float = _num(100.0, 30.0, 2000.0)
    road_width_m: float = _num(9.0, 5.0, 20.0)
    sidewalk_width_m: float = _num(3.0, 1.5, 8.0)
    curb_height_m: float = _num(0.15, 0.0, 0.3)
    building_height_m: tuple[float, float] = (6.0, 30.0)
    buildings_per_100m: float = _num(9.0, 1.0, 20.0)
    trees_per_100m: float = _num(7.0, 0.0, 30.0)
    furniture_per_100m: float = _num(8.0, 0.0, 40.0)
    parked_cars_per_100m: float = _num(4.0, 0.0, 15.0)
    roadway_obstacles_per_100m: float = _num(6.0, 0.0, 15.0)
    # Lateral positions (street frame, metres, left of the centreline positive)
    # where obstacles stand on the roadway; the drives' lines pass beside them.
    roadway_obstacle_lateral_m: tuple[float, float] = (-1.0, 2.1)
    texture_px: int = _num(128, 16, 1024)


@dataclass(frozen=True)
class RobotParams:
    """The 4-wheel skid-steer robot (paper II-G, Fig. 2)."""

    body_length_m: float = _num(0.8, 0.2, 3.0)
    body_width_m: float = _num(0.5, 0.2, 2.0)
    body_height_m: float = _num(0.2, 0.05, 1.0)
    body_mass_kg: float = _num(20.0, 1.0, 500.0)
    wheel_radius_m: float = _num(0.15, 0.03, 0.6)
    wheel_width_m: float = _num(0.1, 0.02, 0.5)
    wheel_mass_kg: float = _num(1.5, 0.1, 50.0)
    wheel_friction: float = _num(1.0, 0.1, 3.0)
    motor_force_nm: float = _num(60.0, 1.0, 1000.0)


@dataclass(frozen=True)
class LidarParams:
    """A 360° multi-beam LiDAR on a mast (default: VLP-16-like)."""

    beams: int = _num(16, 1, 128)
    elevation_deg: tuple[float, float] = (-15.0, 15.0)
    azimuth_steps: int = _num(360, 8, 4096)
    min_range_m: float = _num(0.1, 0.0, 10.0)
    max_range_m: float = _num(30.0, 1.0, 200.0)
    rate_hz: float = _num(10.0, 1.0, 100.0)
    mount_height_m: float = _num(0.3, 0.05, 2.0)
    num_threads: int = _num(1, 0, 64)


@dataclass(frozen=True)
class CameraParams:
    """A Kinect-like RGB-D camera at the robot's front."""

    width_px: int = _num(224, 16, 1024)
    height_px: int = _num(224, 16, 1024)
    hfov_deg: float = _num(57.0, 10.0, 170.0)
    near_m: float = _num(0.05, 0.001, 5.0)
    far_m: float = _num(80.0, 1.0, 1000.0)
    depth_min_m: float = _num(0.4, 0.0, 50.0)
    depth_max_m: float = _num(40.0, 0.5, 65.0)
    mount_height_m: float = _num(0.15, 0.0, 2.0)
    shadows: bool = True


@dataclass(frozen=True)
class ControllerParams:
    """Braitenberg 3b avoidance blended with street-line following (II-H)."""

    cruise_speed_mps: float = _num(1.5, 0.1, 5.0)
    threshold_m: float = _num(1.0, 0.2, 5.0)
    avoid_gain: float = _num(40.0, 0.0, 500.0)
    fade_gain: float = _num(50.0, 0.0, 1000.0)
    brake_gain: float = _num(0.6, 0.0, 1.0)
    line_gain_lateral: float = _num(0.8, 0.0, 20.0)
    line_gain_heading: float = _num(2.0, 0.0, 20.0)
    max_turn_rate_rps: float = _num(1.5, 0.1, 10.0)
    control_azimuth_steps: int = _num(120, 8, 3600)
    # A control return counts only when a neighbouring ray confirms it within this gap
    # (rain drops and speckle are single rays); 0 turns the check off.
    support_gap_m: float = _num(0.15, 0.0, 2.0)
    # Skid-steer wheels slip sideways while turning; the effective track is
    # wider than the geometric one.
    track_slip_factor: float = _num(3.0, 1.0, 6.0)


@dataclass(frozen=True)
class DriveParams:
    """One recorded drive (paper II-J)."""

    condition: str = _choice("clear", CONDITION_NAMES)
    spacing_m: float = _num(0.5, 0.0, 20.0, lo_open=True)
    phase: float = _num(0.0, 0.0, 1.0)
    lateral_offset_m: float = _num(0.0, -4.0, 4.0)
    speed_scale: float = _num(1.0, 0.2, 3.0)
    direction: str = _choice("forward", ("forward", "reverse", "alternate"))
    start_margin_m: float = _num(1.0, 0.0, 20.0)
    seed: int = _num(0, 0, 2**31 - 1)
    # Sensor faults, on top of the condition (robustness sweeps).
    lidar_dropout: float = _num(0.0, 0.0, 0.99)
    lidar_range_sigma_m: float = _num(0.0, 0.0, 1.0)
    camera_exposure: float = _num(1.0, 0.0, 10.0, lo_open=True)
    camera_blackout: bool = False


def _default_query() -> DriveParams:
    return DriveParams(phase=0.5, lateral_offset_m=1.0, speed_scale=0.9,
                       direction="alternate", start_margin_m=1.5, seed=1)


@dataclass(frozen=True)
class DrivesParams:
    map: DriveParams = field(default_factory=DriveParams)
    query: DriveParams = field(default_factory=_default_query)


@dataclass(frozen=True)
class SimParams:
    """Physics and execution settings of the ``simulate`` stage."""

    timestep_s: float = _num(1.0 / 120.0, 1e-4, 0.05)
    solver_iterations: int = _num(10, 1, 200)
    workers: int = _num(2, 1, 64)
    max_time_per_street_s: float = _num(400.0, 10.0, 10000.0)


@dataclass(frozen=True)
class ImagesParams:
    """The ``images`` stage: PCA 2.5D images, IHS fusion, depth-to-2.5D (paper II-A, II-B)."""

    axes: str = _choice("heading", ("heading", "pca"))
    extent_m: float = _num(20.0, 2.0, 100.0)
    height_max_m: float = _num(8.0, 0.5, 50.0)
    density_max: int = _num(8, 1, 255)
    ground_band_m: float = _num(0.25, 0.02, 2.0)
    ground_clearance_m: float = _num(0.05, 0.0, 1.0)
    noise_filter: bool = True
    noise_min_radius_m: float = _num(0.5, 0.01, 10.0)
    noise_spacing_factor: float = _num(6.0, 0.5, 100.0)
    noise_min_close: int = _num(2, 1, 8)
    noise_residual_factor: float = _num(3.0, 0.1, 100.0)
    fusion_mode: str = _choice("replace", ("replace", "blend"))
    fusion_weight: float = _num(1.0, 0.0, 1.0)
    depth_stride: int = _num(2, 1, 16)
    # Extinction (1/m) of the thinned LiDAR views (lidar25d_thinned: the scan as fog
    # would thin it); 0: none are made.
    thinned_beta: float = _num(0.015, 0.0, 1.0)
    workers: int = _num(2, 1, 64)


@dataclass(frozen=True)
class TrainParams:
    """The ``train`` stage: the Table I CNN (paper II-K)."""

    epochs: int = _num(4, 1, 1000)
    batch_size: int = _num(128, 1, 4096)
    learning_rate: float = _num(3e-4, 0.0, 10.0, lo_open=True)
    momentum: float = _num(0.9, 0.0, 1.0)
    labels: str = _choice("street", ("street", "place"))
    place_m: float = _num(10.0, 0.5, 1000.0)
    seed: int = _num(0, 0, 2**31 - 1)
    threads: int = _num(2, 1, 64)
    split_train_fraction: float = _num(0.7, 0.05, 0.95)
    split_seed: int = _num(0, 0, 2**31 - 1)


@dataclass(frozen=True)
class LocalizeParams:
    """The ``localize`` stage: CNN features + K-NN (paper II-D, eq. 8)."""

    feature_layer: str = _choice("pool2", ("pool2", "fc"))
    k: int = _num(1, 1, 100)
    rotate_database: bool = True
    # The `lidar` database also holds each map view thinned as fog thins it
    # (images.thinned_beta), so that a query in fog finds its place.
    thinned_views: bool = True
    pca_dims: int = _num(128, 0, 6272)
    batch_size: int = _num(16, 1, 4096)
    # The K-NN search structure (streetloc/knn.py): brute force is the exact reference.
    index: str = _choice("brute", ("brute", "kdtree", "hnsw"))
    hnsw_m: int = _num(32, 4, 128)
    hnsw_ef_construction: int = _num(80, 8, 1024)
    hnsw_ef_search: int = _num(64, 1, 4096)


@dataclass(frozen=True)
class RobustnessParams:
    """Query-drive variants swept by the ``robustness`` stage (names: see streetloc/robustness.py)."""

    variants: tuple[str, ...] = ("rain", "fog", "dusk", "night", "dropout_10", "dropout_25", "dropout_50",
                                 "noise_2cm", "noise_5cm", "noise_10cm", "exposure_x0.25", "exposure_x0.5",
                                 "exposure_x2", "blackout")
    workers: int = _num(2, 1, 16)  # processes; each variant runs wholly in one


@dataclass(frozen=True)
class Params:
    world: WorldParams = field(default_factory=WorldParams)
    robot: RobotParams = field(default_factory=RobotParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    camera: CameraParams = field(default_factory=CameraParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    drives: DrivesParams = field(default_factory=DrivesParams)
    sim: SimParams = field(default_factory=SimParams)
    images: ImagesParams = field(default_factory=ImagesParams)
    train: TrainParams = field(default_factory=TrainParams)
    localize: LocalizeParams = field(default_factory=LocalizeParams)
    robustness: RobustnessParams = field(default_factory=RobustnessParams)


def _type_name(tp: Any, plural: bool = False) -> str:
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        return f"a list of {len(args)} {_type_name(args[0], plural=True)}"
    if plural:
        return {int: "integers", float: "numbers", bool: "booleans", str: "strings"}.get(tp, str(tp))
    return {int: "an integer", float: "a number", bool: "true/false", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _check_scalar(key: str, value: Any, tp: Any, meta: dict[str, Any]) -> Any:
    if tp is bool:
        ok = isinstance(value, bool)
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif tp is str:
        ok = isinstance(value, str)
    else:  # pragma: no cover - schema error, not user error
        raise TypeError(f"unsupported schema type {tp!r} for {key}")
    choices = meta.get("choices")
    if not ok:
        allowed = f"one of {', '.join(choices)}" if choices else _type_name(tp)
        raise ParamsError(f"{key}: got {value!r}, expected {allowed}")
    if choices and value not in choices:
        raise ParamsError(f"{key}: got {value!r}, expected one of {', '.join(choices)}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None or hi is not None:
        below = lo is not None and (value <= lo if meta.get("lo_open") else value < lo)
        above = hi is not None and value > hi
        if below or above:
            left = "(" if meta.get("lo_open") else "["
            raise ParamsError(f"{key}: got {value!r}, allowed range {left}{lo}, {hi}]")
    return float(value) if tp is float else value


def _build(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ParamsError(f"{prefix or 'params'}: expected a mapping of keys, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            raise ParamsError(f"{prefix}{key}: unknown key (got {data[key]!r}), allowed keys under "
                              f"'{prefix.rstrip('.') or 'top level'}': {', '.join(fields)}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in data:
            continue
        key, value, tp = prefix + name, data[name], hints[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = _build(tp, value, key + ".")
        elif typing.get_origin(tp) is tuple and typing.get_args(tp)[-1] is Ellipsis:
            item = typing.get_args(tp)[0]
            if not isinstance(value, list) or not value:
                raise ParamsError(f"{key}: got {value!r}, expected a non-empty list of "
                                  f"{_type_name(item, plural=True)}")
            kwargs[name] = tuple(_check_scalar(f"{key}[{i}]", v, item, {}) for i, v in enumerate(value))
            if len(set(kwargs[name])) != len(value):
                raise ParamsError(f"{key}: got {value!r}, expected distinct values")
        elif typing.get_origin(tp) is tuple:
            args = typing.get_args(tp)
            if not isinstance(value, list) or len(value) != len(args):
                raise ParamsError(f"{key}: got {value!r}, expected {_type_name(tp)}")
            items = tuple(_check_scalar(f"{key}[{i}]", v, a, {}) for i, (v, a) in
                          enumerate(zip(value, args)))
            if list(items) != sorted(items):
                raise ParamsError(f"{key}: got {value!r}, expected increasing values")
            kwargs[name] = items
        else:
            kwargs[name] = _check_scalar(key, value, tp, dict(f.metadata))
    return cls(**kwargs)


def _check_consistency(p: Params) -> None:
    from streetloc.robustness import variant_overrides

    for i, name in enumerate(p.robustness.variants):
        try:
            variant_overrides(name)
        except ValueError as exc:
            raise ParamsError(f"robustness.variants[{i}]: got {name!r}, {exc}") from None
    w, c, lidar = p.world, p.camera, p.lidar
    if w.streets_x >= w.streets:
        raise ParamsError(f"world.streets_x: got {w.streets_x}, expected 0 (half) or fewer than "
                          f"world.streets ({w.streets})")
    n_x = w.streets_x or -(-w.streets // 2)
    block = w.size_m / (max(n_x, w.streets - n_x) + 1) - w.road_width_m - 2 * w.sidewalk_width_m
    if block < 2.0:
        raise ParamsError(f"world.size_m: got {w.size_m}, too small for {n_x} × {w.streets - n_x} "
                          f"streets: blocks of {block:.1f} m between the sidewalks, at least 2 m allowed")
    if p.localize.thinned_views and p.images.thinned_beta <= 0:
        raise ParamsError("localize.thinned_views: got true, needs the thinned images: "
                          f"images.thinned_beta > 0 (got {p.images.thinned_beta})")
    if c.depth_min_m >= c.depth_max_m:
        raise ParamsError(f"camera.depth_min_m: got {c.depth_min_m}, must be below camera.depth_max_m "
                          f"({c.depth_max_m})")
    if c.near_m >= c.far_m or c.depth_max_m > c.far_m:
        raise ParamsError(f"camera.far_m: got {c.far_m}, must exceed camera.near_m ({c.near_m}) and "
                          f"camera.depth_max_m ({c.depth_max_m})")
    if lidar.min_range_m >= lidar.max_range_m:
        raise ParamsError(f"lidar.min_range_m: got {lidar.min_range_m}, must be below lidar.max_range_m "
                          f"({lidar.max_range_m})")
    if lidar.beams * lidar.azimuth_steps > 16383:
        raise ParamsError(f"lidar.beams: got {lidar.beams}, beams × azimuth_steps "
                          f"({lidar.azimuth_steps}) must be ≤ 16383 (one rayTestBatch call)")
    for side in w.roadway_obstacle_lateral_m:
        if abs(side) > w.road_width_m / 2 - 0.5:
            raise ParamsError(f"world.roadway_obstacle_lateral_m: got {list(w.roadway_obstacle_lateral_m)}, "
                              f"must lie inside the roadway, |value| ≤ {w.road_width_m / 2 - 0.5}")
    for name in ("map", "query"):
        d: DriveParams = getattr(p.drives, name)
        if abs(d.lateral_offset_m) > w.road_width_m / 2 - 1.0:
            raise ParamsError(f"drives.{name}.lateral_offset_m: got {d.lateral_offset_m}, must keep the "
                              f"robot on the roadway, |value| ≤ {w.road_width_m / 2 - 1.0}")


def params_from_dict(data: dict[str, Any]) -> Params:
    """Validate a parsed params mapping and return the typed :class:`Params`."""
    params = _build(Params, data if data is not None else {}, "")
    _check_consistency(params)
    return params


def load_params(path: str | Path = "params.yaml") -> Params:
    """Read and validate a params file; raises :class:`ParamsError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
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


def params_to_dict(params: Any) -> dict[str, Any]:
    """Plain-YAML view of a params dataclass (tuples become lists)."""
    def plain(v: Any) -> Any:
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v
    return plain(dataclasses.asdict(params))
