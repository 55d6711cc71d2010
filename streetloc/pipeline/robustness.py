"""Robustness sweeps: the query drive under another condition or with a sensor fault.

Variant names (``robustness.variants``) and what each changes: :mod:`streetloc.config.variants`
(a condition, ``dropout_<percent>``, ``noise_<n>cm``, ``exposure_x<factor>``, ``blackout``).

Each variant localizes a query drive (same route, seed and everything else)
against the unchanged clear map with the models of the ``drives`` protocol:

* a condition re-records the query drive under it;
* a sensor fault faults the clear query recording's frames (a fault acts on what
  a sensor delivers, never on the controller, so driving again would give the
  same trajectory: :mod:`streetloc.sensor_models.faults`).

A mode whose query recording is byte-identical to the clear drive's (the LiDAR
modes under a camera fault, at dusk or at night; the camera modes under a LiDAR
fault; the oracle whenever the trajectory is the same) would answer exactly as it
did on the clear drive, so its per-query table is the ``localize`` stage's one
(``<out>/modes.json`` says which modes were run and which were taken so). Only
the re-recorded or faulted sensors' frames and their images are written.

The variants run ``robustness.workers`` at a time through the executor
(:mod:`streetloc.core.executor`: local processes or a Dask cluster), the re-recorded ones
first (they take longest); each variant runs wholly in one process, with
single-process simulation, images and ICP and ``train.threads // workers`` torch
threads. Results are merged by variant name, so the order the workers finish in does
not matter; the torch thread count does (oneMKL's sums depend on it), and it follows
from ``robustness.workers`` and ``train.threads``, both params, whatever the backend.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from streetloc.config.variants import variant_overrides
from streetloc.core.protocols import DriveFrames

log = logging.getLogger("streetloc.pipeline.robustness")


def run_robustness_variant(params, name: str, raw_dir, images_dir, models_dir, index_dir, queries_dir,
                           tracked_dir, work_dir, out_json) -> None:
    """Record (or fault) the variant's query drive, make the images its changed sensors feed,
    localize it in every mode against the clear map (the ``localize`` stage's map indexes) and
    track it (the ``track`` stage's filter, on the variant drive's own odometry); write the
    metrics (same keys as ``metrics.json``; the tracked modes as ``<mode>@tracked``)."""
    import json
    import shutil

    import pandas as pd

    from streetloc.cnn.network import set_deterministic
    from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json
    from streetloc.evaluation.tables import table_metrics
    from streetloc.imaging.frames import make_drive_images
    from streetloc.imaging.image_files import read_index
    from streetloc.place.localizer import localize_all
    from streetloc.place.modes import ICP_TARGETS, MODES, TRACKED_MODES, query_sensor
    from streetloc.sensor_models.faults import (
        SENSOR_FILES,
        fault_recording,
        same_recording_of,
        same_trajectory,
    )
    from streetloc.sim.recording import simulate
    from streetloc.tracking.bayes_filter import TrackSpec
    from streetloc.tracking.drive_tracking import track_all

    overrides = variant_overrides(name)
    query = params.drives.query.model_copy(update=overrides)
    variant = params.model_copy(update={"drives": params.drives.model_copy(update={"query": query})})
    set_deterministic(params.train.seed, params.train.threads)
    clear_raw = raw_dir / "query"
    for path in [raw_dir / "map" / "sensors.json", clear_raw / "poses.csv"]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
    with atomic_dir(work_dir) as tmp:
        q_raw = tmp / "raw" / "query"
        if "condition" in overrides:
            simulate(variant.simulation, tmp / "raw", drives=("query",))
            unchanged = {s for s in SENSOR_FILES if same_recording_of(q_raw, clear_raw, s)}
            for sensor in sorted(unchanged):  # the clear drive's frames, byte for byte: not kept twice
                for sub, _ in SENSOR_FILES[sensor]:
                    shutil.rmtree(q_raw / sub)
            same_poses = same_trajectory(q_raw, clear_raw)
        else:
            changed = fault_recording(clear_raw, q_raw, query, params.lidar.min_range_m)
            unchanged, same_poses = set(SENSOR_FILES) - set(changed), True
        if same_poses:
            unchanged.add("poses")
        rerun = tuple(m for m in MODES if query_sensor(m) not in unchanged)
        kinds = tuple(dict.fromkeys(MODES[m].query for m in rerun if MODES[m].query))
        make_drive_images(q_raw, tmp / "images" / "query", variant.images, kinds)
        queries = pd.read_csv(tmp / "images" / "query" / "index.csv")
        sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
        db = read_index(images_dir, "map")
        near: dict = {}
        database = DriveFrames(db, raw_dir / "map", images_dir / "map")
        query = DriveFrames(queries, q_raw, tmp / "images" / "query")
        tables = localize_all(database, query, models_dir, "drives", params.localize, sensors,
                              index_dir, reuse_indexes=True, modes=rerun, neighbours=near)
        poses_path = (q_raw if (q_raw / "poses.csv").is_file() else clear_raw) / "poses.csv"
        tracked = track_all(database, query, pd.read_csv(poses_path), near,
                            TrackSpec(**params.track.model_dump()), sensors,
                            index_dir / f"drives_{ICP_TARGETS}.npz", True, poses_path)
        for mode in MODES:
            if mode not in tables:
                path = queries_dir / f"drives_{mode}.csv"
                if not path.is_file():
                    raise InputError(f"{path}: missing (run the localize stage first)")
                tables[mode] = pd.read_csv(path)
        for mode in TRACKED_MODES:
            if mode not in tracked:
                path = tracked_dir / f"{mode}.csv"
                if not path.is_file():
                    raise InputError(f"{path}: missing (run the track stage first)")
                tracked[mode] = pd.read_csv(path)
        atomic_write_text(tmp / "modes.json", to_json({
            "run": list(rerun), "from_clear_drive": [m for m in MODES if m not in rerun],
            "unchanged_recordings": sorted(unchanged)}))
        metrics = {mode: table_metrics(tables[mode]) for mode in MODES}
        metrics.update({f"{mode}@tracked": table_metrics(tracked[mode]) for mode in TRACKED_MODES})
        atomic_write_text(out_json, to_json(metrics))


@dataclass(frozen=True)
class _VariantTask:
    params: object
    name: str
    raw_dir: Path
    images_dir: Path
    models_dir: Path
    index_dir: Path
    queries_dir: Path
    tracked_dir: Path
    work_dir: Path
    out_json: Path


def _run_variant_task(task: _VariantTask) -> str:
    # A variant re-run after its worker was lost: atomic_dir clears what the first try left.
    run_robustness_variant(task.params, task.name, task.raw_dir, task.images_dir, task.models_dir,
                           task.index_dir, task.queries_dir, task.tracked_dir, task.work_dir, task.out_json)
    return task.name


def run_robustness_sweep(params, raw_dir: Path, images_dir: Path, models_dir: Path, index_dir: Path,
                         queries_dir: Path, tracked_dir: Path, data_out: Path, reports_out: Path) -> None:
    """Every variant of ``robustness.variants``: ``data_out/<variant>/`` (its recordings, images
    and ``modes.json``) and ``reports_out/<variant>.json`` (its metrics), both replaced
    atomically as a whole."""
    from streetloc.core.executor import open_executor
    from streetloc.core.io import atomic_dir

    workers = min(params.robustness.workers, len(params.robustness.variants))
    inner = params.model_copy(update={
        "sim": params.sim.model_copy(update={"workers": 1}),
        "images": params.images.model_copy(update={"workers": 1}),
        "train": params.train.model_copy(update={"threads": max(1, params.train.threads // workers)}),
        "localize": params.localize.model_copy(update={"icp_threads": 1}),
        "track": params.track.model_copy(update={"icp_threads": 1})})
    # Re-recorded variants first: they take longest, and the pool then ends evenly.
    order = sorted(params.robustness.variants, key=lambda v: "condition" not in variant_overrides(v))
    with open_executor(params.executor) as ex, atomic_dir(data_out) as tmp_data, \
            atomic_dir(reports_out) as tmp_reports:
        ex.check_shared(tmp_data)
        tasks = [_VariantTask(inner, v, raw_dir, images_dir, models_dir, index_dir, queries_dir, tracked_dir,
                              tmp_data / v, tmp_reports / f"{v}.json") for v in order]
        for name in ex.map(_run_variant_task, tasks, workers, "robustness", unit="variant", ordered=False):
            log.info("variant %s done", name)
