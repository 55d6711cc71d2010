"""Recording drives: every street of a drive simulated and merged into one data set.

Streets are independent units of work (see :mod:`streetloc.sim.drive`), run
``sim.workers`` at a time through the executor (:mod:`streetloc.core.executor`: local
processes or a Dask cluster), each with its own pybullet client. Their results
are merged in (drive, street) order, so the output is byte-identical to a
serial run whatever the backend and the number of workers.

Per drive, under ``<out>/<drive>/``: ``rgb/``, ``depth/``, ``lidar/`` frames,
``poses.csv``, ``groundtruth.tum``, ``summary.json`` and ``sensors.json``
(camera intrinsics, sensor mounts, LiDAR pattern); a drive's sensor faults are
applied to its recorded frames (:mod:`streetloc.sensor_models.faults`). The drive's clock runs on
from street to street; the transfer between streets is not recorded.

``poses.csv`` columns: ``frame``, ``time_s``; the ground truth ``x y z`` (base, world
frame, m), ``roll pitch yaw`` (rad) and the quaternion ``qx qy qz qw``; ``street``,
``street_name``, ``s_m`` (arc length along the street) and ``lateral_m`` (left of its
centreline); ``condition``; ``avoiding`` (1 while the Braitenberg avoidance acts);
``segment``: the continuous recording the frame belongs to (each street is driven as one,
the robot placed at its start with no knowledge of where: a localizer starts afresh);
``odom_x odom_y odom_yaw``: wheel odometry (:mod:`streetloc.sim.odometry`) in the segment's own
frame, (0, 0, 0) where it starts — no ground truth enters it.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.config.params import ExecutorParams, SimulationParams, params_to_dict
from streetloc.core.executor import Executor
from streetloc.core.io import atomic_write_text, to_json, tum_lines
from streetloc.sensor_models.faults import fault_recording
from streetloc.sensor_models.intensity import detection_threshold
from streetloc.sim.drive import (
    Capture,
    SimContext,
    StreetResult,
    capture_frame,
    drive_street,
    street_direction,
)
from streetloc.sim.robot import robot_geometry
from streetloc.sim.sensors import Lidar, camera_intrinsics
from streetloc.sim.world import street_grid

log = logging.getLogger(__name__)

DRIVES = ("map", "query")
POSE_COLUMNS = ["frame", "time_s", "x", "y", "z", "roll", "pitch", "yaw", "qx", "qy", "qz", "qw",
                "street", "street_name", "s_m", "lateral_m", "condition", "avoiding",
                "segment", "odom_x", "odom_y", "odom_yaw"]
TRANSFER_GAP_S = 1.0


@dataclass(frozen=True)
class _Task:
    params: SimulationParams
    drive: str
    street: int
    out: Path


def _run_task(task: _Task) -> StreetResult:
    # A task re-run after its worker was lost starts from an empty street folder.
    shutil.rmtree(task.out, ignore_errors=True)
    return drive_street(task.params, task.drive, task.street, task.out)


def run_streets(params: SimulationParams, tasks: list[_Task], executor: Executor | None = None
                ) -> Iterator[StreetResult]:
    """Run the tasks, ``params.sim.workers`` at a time (None: in local processes); yields
    results as they finish."""
    executor = executor or Executor(ExecutorParams())
    yield from executor.map(_run_task, tasks, params.sim.workers, "simulate", unit="street",
                            initializer=_init_worker, ordered=False)


def _init_worker() -> None:
    # Each process runs its own single-threaded pybullet; keep what it loads later single-threaded too.
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def sensors_description(params: SimulationParams) -> dict:
    g = robot_geometry(params.robot, params.lidar, params.camera)
    lidar = Lidar(params.lidar)
    return {
        "camera": {"intrinsics": camera_intrinsics(params.camera).as_dict(),
                   "mount_xyz_base": list(g.camera_offset), "depth_png_scale": 1000.0,
                   "depth_min_m": params.camera.depth_min_m, "depth_max_m": params.camera.depth_max_m,
                   "axes": "optical axis = base x; image right = -base y; image down = -base z"},
        "lidar": {"mount_xyz_base": list(g.lidar_offset),
                  "elevation_deg": [float(v) for v in lidar.elevations],
                  "azimuth_steps": params.lidar.azimuth_steps,
                  "min_range_m": params.lidar.min_range_m, "max_range_m": params.lidar.max_range_m,
                  "frame": "x forward, y left, z up, fixed to the robot body",
                  # the PCD's intensity field: round(255·P/P_sat), P = (ρ·cos θ/π)/R² (intensity.py)
                  "intensity_saturation_m": params.lidar.intensity_saturation_m,
                  "detection_threshold": detection_threshold(params.lidar.min_reflectivity,
                                                             params.lidar.max_range_m)},
        "base_height_m": g.base_height,
    }


def simulate(params: SimulationParams, out_dir: Path, drives: tuple[str, ...] = DRIVES,
             executor: Executor | None = None) -> dict[str, dict]:
    """Record the drives into ``out_dir`` (a fresh directory) with ``executor`` (None: local
    processes); returns the summaries."""
    streets = street_grid(params.world)
    tasks = [_Task(params, d, st.index, out_dir / d / f".street{st.index}") for d in drives
             for st in streets]
    results: dict[tuple[str, int], StreetResult] = {}
    t0 = time.perf_counter()
    for res in run_streets(params, tasks, executor):
        results[(res.drive, res.street)] = res
        log.info("%s street %d: %d frames, %.1f m, %d collisions, %.1f s",
                 res.drive, res.street, len(res.frames), res.metres, res.collisions, res.wall_s)
    log.info("simulated %d streets in %.1f s", len(tasks), time.perf_counter() - t0)
    summaries = {}
    for d in drives:
        summaries[d] = _merge_drive(params, d, [results[(d, st.index)] for st in streets],
                                    streets, out_dir / d)
        # The recorder's faults, on the recorded frames (the controller never sees them).
        fault_recording(out_dir / d, out_dir / d, getattr(params.drives, d), params.lidar.min_range_m)
    return summaries


def _merge_drive(params: SimulationParams, drive: str, parts: list[StreetResult], streets: list,
                 out: Path) -> dict:
    for sub in ("rgb", "depth", "lidar"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    rows, clock, frame = [], 0.0, 0
    for segment, res in enumerate(parts):
        src = out / f".street{res.street}"
        for rec in res.frames:
            name, new = f"{rec['local']:05d}", f"{frame:06d}"
            for sub, ext in (("rgb", "png"), ("depth", "png"), ("lidar", "pcd")):
                os.replace(src / sub / f"{name}.{ext}", out / sub / f"{new}.{ext}")
            rows.append({**rec, "frame": frame, "time_s": round(clock + rec["time_s"], 6),
                         "segment": segment})
            frame += 1
        shutil.rmtree(src)
        clock += res.duration_s + TRANSFER_GAP_S
    poses = pd.DataFrame(rows, columns=POSE_COLUMNS)
    atomic_write_text(out / "poses.csv", poses.to_csv(index=False, float_format="%.6f"))
    atomic_write_text(out / "groundtruth.tum",
                      "# timestamp tx ty tz qx qy qz qw\n" + tum_lines(
                          poses["time_s"].to_numpy(), poses[["x", "y", "z"]].to_numpy(),
                          poses[["qx", "qy", "qz", "qw"]].to_numpy()))
    atomic_write_text(out / "sensors.json", to_json(sensors_description(params)))
    dp = getattr(params.drives, drive)
    summary = {
        "drive": drive,
        "condition": dp.condition,
        "frames": frame,
        "collisions": int(sum(r.collisions for r in parts)),
        "avoidance_activations": int(sum(r.avoidance_activations for r in parts)),
        "streets": {},
    }
    for res, st in zip(parts, streets):
        lo, hi = res.s_covered
        summary["streets"][st.name] = {
            "index": st.index,
            "direction": "forward" if street_direction(dp, st.index) > 0 else "reverse",
            "frames": len(res.frames),
            "metres_driven": round(res.metres, 3),
            "coverage": round(float(np.clip((hi - lo) / st.length, 0, 1)), 4),
            "collisions": res.collisions,
            "avoidance_activations": res.avoidance_activations,
            "duration_s": round(res.duration_s, 4),
        }
    summary["params"] = params_to_dict(dp)
    atomic_write_text(out / "summary.json", to_json(summary))
    return summary


def capture_conditions(params: SimulationParams, street_index: int = 1) -> dict[str, Capture]:
    """One frame at the middle of a street under every condition, and in dense fog and heavy
    rain, for the report."""
    from streetloc.config.conditions import CONDITIONS, drive_condition

    conditions = {**CONDITIONS, "fog_mor30": drive_condition("fog", fog_mor_m=30.0),
                  "rain_50mmh": drive_condition("rain", rain_mmh=50.0)}

    with tempfile.TemporaryDirectory(prefix="streetloc-cond-") as work:
        ctx = SimContext.create(params, Path(work))
        try:
            st = ctx.streets[street_index - 1]
            (x, y), = st.to_world([st.length / 2 + 3.0], [params.drives.map.lateral_offset_m])
            ctx.robot.place(float(x), float(y), st.heading)
            return {name: capture_frame(ctx, cond, np.random.default_rng([params.drives.map.seed, 99]))
                    for name, cond in conditions.items()}
        finally:
            ctx.close()
