"""Scale study: the pipeline on cities of 4, 10 and 20 streets (not part of ``dvc repro``).

For each city size the pipeline's own library functions run on the ``drives`` protocol,
stage by stage, each stage in a fresh child process (the names of ``measured.stages``):

* ``simulate``: the map and query drives;
* ``images``: only the LiDAR image kinds the studied modes read;
* ``train_street``, ``train_place``: the LiDAR 2.5D CNN with street labels and with place
  labels (``train.labels``);
* ``localize_street``, ``localize_place``: ``lidar`` and ``lidar_icp`` with that CNN;
  ``localize_baselines``: ``scancontext`` and ``oracle``, which use no CNN, once. Each
  distance mode's nearest views are saved as the pipeline's ``localize`` stage saves them
  (``localize.write_neighbours``), for the track stages;
* ``track_street``, ``track_place``: the pipeline's ``track`` stage
  (``streetloc.tracking.drive_tracking.track_all``, the Bayes filter of
  ``streetloc.tracking.bayes_filter`` over the map's
  views along the query drive's wheel odometry, with the base params' ``track`` and
  ``odometry`` sections) on ``lidar`` with that CNN, and ``lidar_icp`` refined from the
  tracked ``lidar`` estimate; ``track_baselines``: ``scancontext``. ``oracle`` saves no
  neighbours and is not tracked (nor is it in the pipeline). The ICP targets of the
  tracked matches are built from the map scans (the pipeline's track stage reads the same
  targets from the file its localize stage saved).

Then the metrics of ``streetloc.evaluation.tables.table_metrics``: street accuracy, ``med_m`` and
``recall1_5m`` of every mode, single frame (``metrics.<mode>``) and tracked
(``metrics.<mode>@tracked``, with ``first_fix_m`` as well: the metres driven before a
lasting fix within 5 m, mean over the drive's segments), per label type for the CNN modes
(``street``, ``place``; ``none`` for the others), and which label type does better
(``better_labels``).

Sizes (``--sizes``, ``N`` or ``N:SIDE_M``): 4 streets in 100 m (2 × 2, 0.01 km², the
pipeline's ``params.yaml``), 10 streets in 500 m (5 × 5, 0.25 km²), 20 streets in
1000 m (10 × 10, 1 km²). Everything else is ``--base-params`` (default ``params.yaml``)
unless a flag says otherwise; ``sim.max_time_per_street_s`` grows with the street
length (4 times a street's drive at cruise speed, never below the base value) so that long
streets are driven to their end. The K-NN index (``--index``) is ``auto`` by default:
brute force (exact) up to ``--brute-max-rows`` database rows, Faiss HNSW above (the
brute search holds queries × rows distances in memory); the JSON says which ran.

Measurements per stage: ``wall_s``, the child process's wall time (from its start to
its exit, imports included); ``main_rss_mib``, the stage process's own peak RSS
(``getrusage(RUSAGE_SELF).ru_maxrss``); ``worker_rss_mib``, the peak RSS of the largest
of its worker processes (``getrusage(RUSAGE_CHILDREN).ru_maxrss`` in the stage process,
after its pools were joined); ``peak_rss_mib``, the larger of the two (the peak memory
per worker); ``tree_rss_mib``, the largest sum of RSS over the stage's whole process
tree, sampled by psutil every 0.2 s (null without psutil). These are measurements, so
they change from run to run; every other figure in ``scale.json`` is deterministic.

Outputs under ``--out`` (default ``reports/scale``): ``scale.json`` (rewritten after each
size) and ``scale.png`` (street accuracy, ``med_m`` and ``recall1_5m`` against the city's
area, per mode and label type: single frames solid, tracked dashed). The commands that
regenerate the committed results:

    python benchmarks/scale_study.py --sizes 4,10 --spacing 2 --out reports/scale
    python benchmarks/scale_study.py --sizes 4,10,20 --spacing 2 --out reports/scale   # 1 km² as well

(``--spacing 2``: a frame every 2 m on both drives, a quarter of the pipeline's, so that the
0.25 km² city runs in about 25 minutes on two cores; without it, about four times that.)

Memory (``--memory``): ``lean`` (default) sets ``train.micro_batch`` 8, ``train.stream_images``
and ``localize.low_memory`` (docs/scale_and_memory.md: the same CNN to float rounding, every stage
within 1 GiB at 0.25 km²); ``base`` runs the base params' values.

A quick check of the script itself, on the smoke configuration (a few minutes):

    python benchmarks/scale_study.py --base-params tests/smoke.params.yaml --sizes 4:60 \\
        --spacing 4 --epochs 1 --out /tmp/scale_check
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

log = logging.getLogger("scale_study")

DEFAULT_SIDES = {4: 100.0, 10: 500.0, 20: 1000.0}  # streets → side of the square city, m
LEAN_MICRO_BATCH = 8  # --memory lean: benchmarks/bench_cnn.py --part micro
MODES_STUDIED = ("lidar", "lidar_icp", "scancontext", "oracle")
CNN_MODES = ("lidar", "lidar_icp")  # the modes whose answers depend on the CNN (and so on its labels)
BASELINE_MODES = ("scancontext", "oracle")
TRACKED = "@tracked"  # metrics key suffix of a mode filtered over the drive (``lidar@tracked``)
TRACKED_CNN = ("lidar",)  # distance modes tracked with each CNN; ``track_all`` refines ``lidar_icp`` from it
TRACKED_BASELINES = ("scancontext",)
TRACKED_STUDIED = tuple(f"{m}{TRACKED}" for m in ("lidar", "lidar_icp", "scancontext"))
LABELS = ("street", "place")
METRICS = ("street_accuracy", "med_m", "recall1_5m")
PROTOCOL = "drives"
MAX_TIME_FACTOR = 4.0  # sim.max_time_per_street_s: at least this many times a street's drive at cruise speed


# ---------------------------------------------------------------------------------------------
# Stages: each runs in its own child process (``--stage NAME --spec FILE``).


def _load(spec: dict):
    from streetloc.config.params import load_params

    return load_params(spec["params"])


def _drive_kinds(p) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The image kinds of the map drive and of the query drive that the CNN modes read."""
    from streetloc.imaging.kinds import KINDS
    from streetloc.place.localizer import database_blocks
    from streetloc.place.modes import MODES

    map_kinds, query_kinds = set(), set()
    for name in CNN_MODES:
        mode = MODES[name]
        if mode.kind != "cnn":
            continue
        map_kinds |= {mode.source} | {b.kind for b in database_blocks(mode, p.localize)}
        query_kinds.add(mode.query)
    return tuple(k for k in KINDS if k in map_kinds), tuple(k for k in KINDS if k in query_kinds)


def stage_simulate(spec: dict) -> dict:
    from streetloc.sim.recording import simulate

    p = _load(spec)
    raw = Path(spec["work"]) / "raw"
    shutil.rmtree(raw, ignore_errors=True)
    summaries = simulate(p.simulation, raw)
    out = {}
    for drive, s in summaries.items():
        out[drive] = {"frames": int(s["frames"]),
                      "metres": round(sum(v["metres_driven"] for v in s["streets"].values()), 3),
                      "min_coverage": min(v["coverage"] for v in s["streets"].values()),
                      "collisions": int(s["collisions"])}
    return out


def stage_images(spec: dict) -> dict:
    from streetloc.imaging.frames import make_drive_images

    p = _load(spec)
    work = Path(spec["work"])
    shutil.rmtree(work / "images", ignore_errors=True)
    kinds = dict(zip(("map", "query"), _drive_kinds(p)))
    out = {}
    for drive, drive_kinds in kinds.items():
        index = make_drive_images(work / "raw" / drive, work / "images" / drive, p.images, drive_kinds)
        out[drive] = {"kinds": list(drive_kinds), "images": len(index) * len(drive_kinds)}
    return out


def stage_train(spec: dict) -> dict:
    import numpy as np

    from streetloc.cnn.network import save_model
    from streetloc.cnn.training import model_path, train_source
    from streetloc.config.params import params_to_dict
    from streetloc.core.protocols import labels_for, protocol_frames
    from streetloc.imaging.image_files import read_index

    p = _load(spec)
    tp = p.train.model_copy(update={"labels": spec["labels"]})
    work = Path(spec["work"])
    images = work / "images"
    models = work / f"models_{tp.labels}"
    shutil.rmtree(models, ignore_errors=True)
    models.mkdir(parents=True)
    map_index, query_index = read_index(images, "map"), read_index(images, "query")
    db, db_drive, _, _ = protocol_frames(PROTOCOL, map_index, query_index, tp.split_train_fraction,
                                         tp.split_seed)
    labels = labels_for(db, tp.labels, tp.place_m)
    classes = sorted(set(labels))
    y = np.searchsorted(classes, labels)
    source = spec["source"]  # the lidar mode's (localize.MODES), named by the caller: importing
    # streetloc.place.localizer here would load Open3D into the training process, 240 MB of its peak
    model, curve = train_source(tp, images / db_drive, db, source, y, len(classes))
    meta = {"protocol": PROTOCOL, "source": source, "train": params_to_dict(tp), "n_train": len(db),
            "final_loss": curve[-1]["loss"]}
    path = model_path(models, PROTOCOL, source)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_model(path, model, classes, meta)
    return {"classes": len(classes), "n_train": len(db), "iterations": len(curve),
            "final_loss": round(float(curve[-1]["loss"]), 6),
            "final_accuracy": round(float(curve[-1]["accuracy"]), 6)}


def stage_localize(spec: dict) -> dict:
    from streetloc.cnn.network import set_deterministic
    from streetloc.core.io import atomic_write_text
    from streetloc.core.protocols import DriveFrames, protocol_frames
    from streetloc.imaging.image_files import read_index
    from streetloc.place.localizer import localize_all, write_neighbours

    p = _load(spec)
    tp, lp = p.train, p.localize.model_copy(update={"index": spec["index"]})
    work = Path(spec["work"])
    raw, images = work / "raw", work / "images"
    set_deterministic(tp.seed, tp.threads)
    map_index, query_index = read_index(images, "map"), read_index(images, "query")
    db, db_drive, queries, q_drive = protocol_frames(PROTOCOL, map_index, query_index,
                                                     tp.split_train_fraction, tp.split_seed)
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    label = spec["labels"]
    models = work / f"models_{label if label != 'none' else 'street'}"  # unused by the baselines
    modes = tuple(spec["modes"])
    near: dict = {}
    tables = localize_all(DriveFrames(db, raw / db_drive, images / db_drive),
                          DriveFrames(queries, raw / q_drive, images / q_drive), models, PROTOCOL, lp,
                          sensors, modes=modes, neighbours=near)
    queries_dir, neighbours_dir = work / "queries", work / "neighbours"
    queries_dir.mkdir(exist_ok=True)
    neighbours_dir.mkdir(exist_ok=True)
    for name, table in tables.items():
        atomic_write_text(queries_dir / f"{label}_{name}.csv", table.to_csv(index=False, float_format="%.6f"))
    for name, arrays in near.items():  # what the track stage filters
        write_neighbours(neighbours_dir / f"{label}_{name}.npz", queries["frame"].to_numpy(),
                         db["frame"].to_numpy(), arrays)
    return {"queries": len(queries), "database_frames": len(db)}


def stage_track(spec: dict) -> dict:
    """The pipeline's track stage (``streetloc.pipeline.track.run_track_stage``) on the study's files."""
    import pandas as pd

    from streetloc.core.io import atomic_write_text
    from streetloc.core.protocols import DriveFrames, protocol_frames
    from streetloc.imaging.image_files import read_index
    from streetloc.tracking.bayes_filter import TrackSpec
    from streetloc.tracking.drive_tracking import read_neighbours, track_all, tracking_summary

    p = _load(spec)
    tp = p.train
    work = Path(spec["work"])
    raw, images = work / "raw", work / "images"
    map_index, query_index = read_index(images, "map"), read_index(images, "query")
    db, db_drive, queries, q_drive = protocol_frames(PROTOCOL, map_index, query_index,
                                                     tp.split_train_fraction, tp.split_seed)
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    poses_path = raw / q_drive / "poses.csv"
    label = spec["labels"]
    neighbours = {name: read_neighbours(work / "neighbours" / f"{label}_{name}.npz",
                                        queries["frame"].to_numpy(), db["frame"].to_numpy())
                  for name in spec["modes"]}
    # No targets file: the ICP targets of the tracked matches' map frames are built from the map
    # scans, as the study's localize stage builds them for the single-frame matches.
    tables = track_all(DriveFrames(db, raw / db_drive), DriveFrames(queries, raw / q_drive),
                       pd.read_csv(poses_path),
                       neighbours, TrackSpec(**p.track.model_dump()), sensors, None, False, poses_path)
    tracked_dir = work / "tracked"
    tracked_dir.mkdir(exist_ok=True)
    for name, table in tables.items():
        atomic_write_text(tracked_dir / f"{label}_{name}.csv", table.to_csv(index=False, float_format="%.6f"))
    summaries = {name: tracking_summary(table) for name, table in tables.items()}
    for name, summary in summaries.items():
        log.info("tracked %s (%s labels): first fix %.1f m", name, label, summary["first_fix_m"])
    return summaries


STAGES = {"simulate": stage_simulate, "images": stage_images, "train": stage_train,
          "localize": stage_localize, "track": stage_track}


def run_stage_here(name: str, spec_file: Path) -> None:
    """The child process's side: run the stage, then write its result and peak memory."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    spec = json.loads(spec_file.read_text())
    result = STAGES[name](spec)
    main_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    worker_rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    Path(spec["result"]).write_text(json.dumps({"result": result, "main_rss_mib": main_rss,
                                                "worker_rss_mib": worker_rss}))


# ---------------------------------------------------------------------------------------------
# The parent: one child per stage, timed and watched.


def _tree_rss_sampler(pid: int, stop: threading.Event, peak: list[float]) -> None:
    try:
        import psutil
    except ImportError:
        peak.append(math.nan)
        return
    try:
        root = psutil.Process(pid)
    except psutil.Error:
        return
    while not stop.is_set():
        total = 0
        try:
            for proc in [root, *root.children(recursive=True)]:
                try:
                    total += proc.memory_info().rss
                except psutil.Error:
                    pass
        except psutil.Error:
            break
        peak[0] = max(peak[0], total / 2**20)
        stop.wait(0.2)


def run_stage(name: str, spec: dict, work: Path) -> tuple[dict, dict]:
    """Run stage ``name`` in a child process; (its result, its measurements)."""
    tag = "_".join([name, *(str(spec[k]) for k in ("labels",) if k in spec)])
    spec = {**spec, "work": str(work), "result": str(work / f".{tag}.result.json")}
    spec_file = work / f".{tag}.spec.json"
    spec_file.write_text(json.dumps(spec))
    Path(spec["result"]).unlink(missing_ok=True)
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # as the Makefile runs dvc
        env.setdefault(var, "1")
    log.info("stage %s: starting", tag)
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--stage", name,
                             "--spec", str(spec_file)], env=env)
    peak, stop = [0.0], threading.Event()
    sampler = threading.Thread(target=_tree_rss_sampler, args=(proc.pid, stop, peak), daemon=True)
    sampler.start()
    rc = proc.wait()
    wall = time.perf_counter() - t0
    stop.set()
    sampler.join()
    if rc != 0:
        raise RuntimeError(f"stage {tag} failed (exit status {rc})")
    out = json.loads(Path(spec["result"]).read_text())
    tree = None if len(peak) > 1 or math.isnan(peak[0]) else round(peak[0], 1)
    main_rss, worker_rss = out["main_rss_mib"], out["worker_rss_mib"]
    measured = {"wall_s": round(wall, 2), "peak_rss_mib": round(max(main_rss, worker_rss), 1),
                "main_rss_mib": round(main_rss, 1), "worker_rss_mib": round(worker_rss, 1),
                "tree_rss_mib": tree}
    log.info("stage %s: %.1f s, peak RSS %.0f MiB per process, %s MiB over the tree", tag, wall,
             measured["peak_rss_mib"], tree)
    return out["result"], measured


def size_params(base: dict, streets: int, side_m: float, args: argparse.Namespace) -> dict:
    """The base params with the city's size and the command line's overrides."""
    from streetloc.config.params import params_from_dict, params_to_dict

    d = json.loads(json.dumps(base or {}))
    world = d.setdefault("world", {})
    world.update({"streets": streets, "streets_x": 0, "size_m": float(side_m)})
    drives = d.setdefault("drives", {})
    if args.spacing is not None:
        for drive in ("map", "query"):
            drives.setdefault(drive, {})["spacing_m"] = float(args.spacing)
    if args.epochs is not None:
        d.setdefault("train", {})["epochs"] = args.epochs
    if args.memory == "lean":  # docs/scale_and_memory.md: the same CNN to float rounding, a smaller peak
        d.setdefault("train", {}).update({"micro_batch": LEAN_MICRO_BATCH, "stream_images": True})
        d.setdefault("localize", {})["low_memory"] = True
    if args.workers is not None:
        d.setdefault("sim", {})["workers"] = args.workers
        d.setdefault("images", {})["workers"] = args.workers
    p = params_from_dict(d)
    cruise = p.controller.cruise_speed_mps * min(p.drives.map.speed_scale, p.drives.query.speed_scale)
    needed = MAX_TIME_FACTOR * side_m / cruise
    d.setdefault("sim", {})["max_time_per_street_s"] = float(min(10000.0, max(p.sim.max_time_per_street_s,
                                                                             math.ceil(needed))))
    return params_to_dict(params_from_dict(d))


def table_figures(path: Path) -> dict:
    import pandas as pd

    from streetloc.evaluation.tables import table_metrics

    m = table_metrics(pd.read_csv(path))
    extra = {"first_fix_m": m["first_fix_m"]} if "first_fix_m" in m else {}  # a tracked table's
    return {"n_queries": m["n_queries"], **{k: m[k] for k in METRICS}, **extra}


def better(a: dict, b: dict, key: str, higher: bool) -> str:
    if a[key] == b[key]:
        return "tie"
    return LABELS[0] if (a[key] > b[key]) == higher else LABELS[1]


def label_verdict(a: dict, b: dict) -> dict[str, str]:
    """Which label type (street ``a``, place ``b``) localizes better, figure by figure."""
    out = {"by_med_m": better(a, b, "med_m", higher=False),
           "by_street_accuracy": better(a, b, "street_accuracy", higher=True),
           "by_recall1_5m": better(a, b, "recall1_5m", higher=True)}
    if "first_fix_m" in a and "first_fix_m" in b:
        out["by_first_fix_m"] = better(a, b, "first_fix_m", higher=False)
    return out


def collect_metrics(work: Path, labels: tuple[str, ...]) -> dict[str, dict]:
    """``metrics[mode][label]``: single-frame modes from ``queries/``, tracked ones from ``tracked/``."""
    metrics: dict[str, dict] = {}
    for mode in (*MODES_STUDIED, *TRACKED_STUDIED):
        base, tracked = mode.removesuffix(TRACKED), mode.endswith(TRACKED)
        folder = work / ("tracked" if tracked else "queries")
        for label in (labels if base in CNN_MODES else ("none",)):
            metrics.setdefault(mode, {})[label] = table_figures(folder / f"{label}_{base}.csv")
    return metrics


def study_size(streets: int, side_m: float, base: dict, args: argparse.Namespace, work: Path) -> dict:
    from streetloc.config.params import params_from_dict
    from streetloc.place.localizer import database_blocks
    from streetloc.place.modes import MODES

    work.mkdir(parents=True, exist_ok=True)
    pd_ = size_params(base, streets, side_m, args)
    (work / "params.yaml").write_text(yaml.safe_dump(pd_, sort_keys=False))
    p = params_from_dict(pd_)
    n_x = p.world.streets_x or -(-streets // 2)
    spec = {"params": str(work / "params.yaml")}
    stages: dict[str, dict] = {}
    sim, stages["simulate"] = run_stage("simulate", spec, work)
    img, stages["images"] = run_stage("images", spec, work)
    rows = len(database_blocks(MODES["lidar"], p.localize)) * sim["map"]["frames"]
    index = args.index if args.index != "auto" else ("brute" if rows <= args.brute_max_rows else "hnsw")
    labels = LABELS if args.labels == "both" else (args.labels,)
    trained = {}
    for label in labels:
        train_spec = {**spec, "labels": label, "source": MODES["lidar"].source}
        trained[label], stages[f"train_{label}"] = run_stage("train", train_spec, work)
    for label in labels:
        _, stages[f"localize_{label}"] = run_stage(
            "localize", {**spec, "labels": label, "index": index, "modes": list(CNN_MODES)}, work)
    _, stages["localize_baselines"] = run_stage(
        "localize", {**spec, "labels": "none", "index": index, "modes": list(BASELINE_MODES)}, work)
    for label in labels:
        _, stages[f"track_{label}"] = run_stage(
            "track", {**spec, "labels": label, "modes": list(TRACKED_CNN)}, work)
    _, stages["track_baselines"] = run_stage(
        "track", {**spec, "labels": "none", "modes": list(TRACKED_BASELINES)}, work)
    metrics = collect_metrics(work, labels)
    verdict = {}
    if len(labels) == 2:
        for mode in (*CNN_MODES, *(f"{m}{TRACKED}" for m in CNN_MODES)):
            verdict[mode] = label_verdict(metrics[mode][LABELS[0]], metrics[mode][LABELS[1]])
    frames = sim["map"]["frames"] + sim["query"]["frames"]
    metres = sim["map"]["metres"] + sim["query"]["metres"]
    n_images = img["map"]["images"] + img["query"]["images"]
    return {
        "streets": streets, "grid": f"{n_x}x{streets - n_x}", "size_m": side_m,
        "area_km2": round(side_m * side_m / 1e6, 6),
        "map_frames": sim["map"]["frames"], "query_frames": sim["query"]["frames"],
        "map_metres": sim["map"]["metres"], "query_metres": sim["query"]["metres"],
        "min_street_coverage": min(sim["map"]["min_coverage"], sim["query"]["min_coverage"]),
        "collisions": sim["map"]["collisions"] + sim["query"]["collisions"],
        "image_kinds": {d: img[d]["kinds"] for d in ("map", "query")},
        "database_rows": {"lidar": rows, "lidar_icp": rows, "scancontext": sim["map"]["frames"],
                          "oracle": sim["map"]["frames"]},
        "index": {"lidar": index, "lidar_icp": index, "scancontext": "ring-key k-d tree",
                  "oracle": "brute (positions)"},
        "train": trained,
        "metrics": metrics,
        "better_labels": verdict,
        "sim_max_time_per_street_s": p.sim.max_time_per_street_s,
        "track": p.track.model_dump(),
        "measured": {
            "stages": stages,
            "simulate_ms_per_frame": round(1000 * stages["simulate"]["wall_s"] / frames, 2),
            "simulate_ms_per_metre": round(1000 * stages["simulate"]["wall_s"] / metres, 2),
            "images_ms_per_image": round(1000 * stages["images"]["wall_s"] / n_images, 2),
            "total_wall_s": round(sum(s["wall_s"] for s in stages.values()), 1),
        },
    }


LABEL_MARKERS = {"street": "o", "place": "s", "none": "^"}


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METRICS), figsize=(5 * len(METRICS) + 3, 4), layout="constrained")
    area = [r["area_km2"] for r in results]
    order = (*MODES_STUDIED, *TRACKED_STUDIED)
    series = sorted({(m, lab) for r in results for m, by in r["metrics"].items() for lab in by},
                    key=lambda s: (order.index(s[0]), s[1]))
    # One colour per single-frame mode and label type, shared by its tracked line (dashed).
    pairs = sorted({(m.removesuffix(TRACKED), lab) for m, lab in series},
                   key=lambda s: (MODES_STUDIED.index(s[0]), s[1]))
    colours = {pair: f"C{i % 10}" for i, pair in enumerate(pairs)}
    for ax, key in zip(axes, METRICS):
        for mode, label in series:
            ys = [r["metrics"].get(mode, {}).get(label, {}).get(key, math.nan) for r in results]
            name = mode if label == "none" else f"{mode} ({label} labels)"
            ax.plot(area, ys, label=name, color=colours[(mode.removesuffix(TRACKED), label)],
                    marker=LABEL_MARKERS[label], linestyle="--" if mode.endswith(TRACKED) else "-")
        if len(set(area)) > 1:
            ax.set_xscale("log")
        ax.set_xticks(area, [f"{r['streets']} streets\n{r['area_km2']:g} km²" for r in results])
        ax.minorticks_off()
        ax.set_xlabel("city area (km²)")
        ax.set_ylabel(key)
        ax.set_title(f"{key} against city size ({PROTOCOL} protocol)")
        ax.grid(alpha=0.3)
    # Beside the panels: a dozen series would cover one panel's points.
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center", fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def parse_sizes(text: str) -> list[tuple[int, float]]:
    out = []
    for item in text.split(","):
        n, _, side = item.strip().partition(":")
        streets = int(n)
        if not side and streets not in DEFAULT_SIDES:
            raise argparse.ArgumentTypeError(f"size {item}: give the side in metres, e.g. {streets}:500")
        out.append((streets, float(side) if side else DEFAULT_SIDES[streets]))
    return out


def canonical_command(args: argparse.Namespace) -> str:
    """The command line that regenerates the outputs (the work directory left out)."""
    parts = ["python", "benchmarks/scale_study.py", "--sizes", args.sizes, "--out", str(args.out)]
    if args.base_params != "params.yaml":
        parts += ["--base-params", args.base_params]
    for flag in ("spacing", "epochs", "workers"):
        if getattr(args, flag) is not None:
            parts += [f"--{flag}", str(getattr(args, flag))]
    if args.index != "auto":
        parts += ["--index", args.index]
    elif args.brute_max_rows != 20000:
        parts += ["--brute-max-rows", str(args.brute_max_rows)]
    if args.labels != "both":
        parts += ["--labels", args.labels]
    if args.memory != "lean":
        parts += ["--memory", args.memory]
    return " ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="4,10", help="comma-separated N or N:SIDE_M (default 4,10)")
    ap.add_argument("--base-params", default="params.yaml", help="params the sizes start from")
    ap.add_argument("--spacing", type=float, default=None, help="drives.{map,query}.spacing_m (m)")
    ap.add_argument("--epochs", type=int, default=None, help="train.epochs")
    ap.add_argument("--workers", type=int, default=None, help="sim.workers and images.workers")
    ap.add_argument("--index", choices=("auto", "brute", "kdtree", "hnsw"), default="auto")
    ap.add_argument("--brute-max-rows", type=int, default=20000,
                    help="--index auto: brute force up to this many database rows, hnsw above")
    ap.add_argument("--labels", choices=("street", "place", "both"), default="both")
    ap.add_argument("--memory", choices=("lean", "base"), default="lean",
                    help="lean (default): train.micro_batch 8, train.stream_images and localize.low_memory "
                         "on; base: those as the base params have them")
    ap.add_argument("--out", type=Path, default=Path("reports/scale"))
    ap.add_argument("--work", type=Path, default=None, help="work directory (default: a temporary one, "
                    "removed size by size; a given one is kept)")
    ap.add_argument("--stage", help=argparse.SUPPRESS)
    ap.add_argument("--spec", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.stage:
        run_stage_here(args.stage, args.spec)
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    sizes = parse_sizes(args.sizes)
    base = yaml.safe_load(Path(args.base_params).read_text())
    keep = args.work is not None
    work_root = args.work or Path(tempfile.mkdtemp(prefix="scale_study_", dir="/tmp"))
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"command": canonical_command(args), "base_params": args.base_params, "protocol": PROTOCOL,
           "modes": list(MODES_STUDIED), "tracked_modes": list(TRACKED_STUDIED),
           "index_rule": (f"brute force up to {args.brute_max_rows} database rows, hnsw above"
                          if args.index == "auto" else args.index),
           "measured_how": "wall_s: the stage's child process, start to exit; main_rss_mib / worker_rss_mib: "
                           "getrusage ru_maxrss of the stage process (RUSAGE_SELF) and of its largest "
                           "worker process (RUSAGE_CHILDREN); peak_rss_mib: their maximum; tree_rss_mib: "
                           "the largest summed RSS of the process tree, sampled by psutil every 0.2 s",
           "sizes": []}
    for streets, side in sizes:
        log.info("city of %d streets, %.0f m × %.0f m", streets, side, side)
        work = work_root / f"streets{streets}_{side:g}m"
        doc["sizes"].append(study_size(streets, side, base, args, work))
        (args.out / "scale.json").write_text(json.dumps(doc, indent=2) + "\n")
        plot(doc["sizes"], args.out / "scale.png")
        r = doc["sizes"][-1]
        for mode, by in r["metrics"].items():
            for label, m in by.items():
                fix = f"  first fix {m['first_fix_m']:.1f} m" if "first_fix_m" in m else ""
                log.info("%2d streets  %-20s %-6s street accuracy %.3f  med %.2f m  recall@1 5 m %.3f%s",
                         streets, mode, label, m["street_accuracy"], m["med_m"], m["recall1_5m"], fix)
        if not keep:
            shutil.rmtree(work, ignore_errors=True)
    if not keep:
        shutil.rmtree(work_root, ignore_errors=True)
    log.info("wrote %s and %s", args.out / "scale.json", args.out / "scale.png")


if __name__ == "__main__":
    main()
