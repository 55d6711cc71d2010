"""How far one camera frame can localize in a LiDAR map (prints JSON; not a test).

The camera-only modes answer from one Kinect-like depth frame: a 57° wedge, its depth noise
growing with the range squared. This measures, on one city's outputs (``.`` or
``scale/cities/<city>/`` after ``dvc checkout``), the ``drives`` protocol:

``--part visibility``: how many query frames show the camera anything at all. A frame whose
depth, sampled at the LiDAR's beams, leaves no point above the ground (the 2.5D image blank:
``depth25d_pixels`` 0 in the query's ``index.csv``) is a camera facing out of the city over open
ground within its 40 m; blank views of the map's street ends all look alike. Per pixel count
band: the queries and the pipeline's ``depth25d`` and ``depth25d_rerank`` Recall@1 5 m
(``reports/queries/``); and the ceiling one frame at a time if every frame that shows anything
were right and the blank ones as right as now.

``--part descriptors``: the ``depth25d`` mode (the query's beam-sampled depth 2.5D against the
map's LiDAR wedges, turned wedges included, K-NN over the pool2 features) with its CNN trained
otherwise than the pipeline trains it (Table I on the map's LiDAR wedges, street labels):

* ``place``: place labels (``train.place_m`` segments along each street) instead of streets;
* ``wedges_and_camera``: the map drive's own camera depth 2.5D images added to the training
  set with the labels of their frames (a cross-modal classifier), street or place labels;
* ``place_8_epochs``: place labels, twice the epochs;
* ``camera_to_camera``: the database the map drive's own camera depth 2.5D images (same
  sensor as the query, no LiDAR), the CNN trained on them: what the camera's frame holds
  against a map made by the same camera. The map's camera faces one way only, so the
  figures are given for the queries facing the map drive's way as well.

Per variant: street accuracy, Recall@1 5 m (all queries, and those facing the map's way or
the other), the training seconds.

``--part denoise``: the pipeline's ``depth25d`` model and database, the query's depth image
median-filtered over ``--windows`` k × k pixels (valid readings only) before it is sampled at the
LiDAR's beams: how much of the gap is the depth sensor's noise (σ = ``depth_noise_k`` · z²,
about 1 m at 25 m), which smears the walls the LiDAR wedges show as lines.

``--part icp``: geometric verification's reach, with ``depth25d_icp``'s registration (the
depth cloud against the map scan, its 2 m check):

* ``at_true_place``: each query registered at the map frame nearest its true position,
  facing its way (the best candidate any descriptor could give): the share accepted;
* ``exhaustive``: ``--queries`` queries evenly spaced along the drive, each registered at every
  ``--stride``-th map frame facing either way, the best accepted fit kept: Recall@1 5 m of a
  search by registration alone (no descriptor), and how often the accepted best is the
  right place.

    python benchmarks/camera_bounds.py --part visibility [--city scale/cities/streets10]
    python benchmarks/camera_bounds.py --part descriptors [--city scale/cities/streets10]
    python benchmarks/camera_bounds.py --part denoise --windows 1,5,9
    python benchmarks/camera_bounds.py --part icp --queries 60 --stride 2
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
import warnings
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "2")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

from streetloc.cnn.network import TrainConfig, save_model, train_cnn  # noqa: E402
from streetloc.cnn.training import model_path  # noqa: E402
from streetloc.config.params import Params, load_params  # noqa: E402
from streetloc.core.io import write_rgb_png  # noqa: E402
from streetloc.core.protocols import DriveFrames, labels_for, protocol_frames  # noqa: E402
from streetloc.evaluation.tables import table_metrics  # noqa: E402
from streetloc.icp.query_icp import register_at_matches, wrap_angles  # noqa: E402
from streetloc.icp.registration import icp_spec  # noqa: E402
from streetloc.imaging.frames import frame_images, image_specs, load_frame  # noqa: E402
from streetloc.imaging.image_files import load_images, read_index  # noqa: E402
from streetloc.place.localizer import localize_mode  # noqa: E402
from streetloc.place.modes import MODES, Mode  # noqa: E402

# name: (training image kinds, labels, epochs factor, mode)
CAMERA_TO_CAMERA = Mode("cnn", "depth25d", "depth25d", None, "depth25d")
VARIANTS = {
    "pipeline": (("lidar25d_fov",), "street", 1, MODES["depth25d"]),
    "place": (("lidar25d_fov",), "place", 1, MODES["depth25d"]),
    "wedges_and_camera": (("lidar25d_fov", "depth25d"), "street", 1, MODES["depth25d"]),
    "wedges_and_camera_place": (("lidar25d_fov", "depth25d"), "place", 1, MODES["depth25d"]),
    "place_8_epochs": (("lidar25d_fov",), "place", 2, MODES["depth25d"]),
    "camera_to_camera": (("depth25d",), "street", 1, CAMERA_TO_CAMERA),
}


def drives_frames(images: Path, p: Params) -> tuple[pd.DataFrame, str, pd.DataFrame, str]:
    """The ``drives`` protocol's database and queries: (rows, drive, rows, drive)."""
    return protocol_frames("drives", read_index(images, "map"), read_index(images, "query"),
                           p.train.split_train_fraction, p.train.split_seed)


def same_facing(queries: pd.DataFrame, db: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Per query, the map frame nearest its true position and whether the query faces the
    map drive's way there (headings within 90°)."""
    _, nearest = cKDTree(db[["x", "y"]].to_numpy()).query(queries[["x", "y"]].to_numpy())
    turn = wrap_angles(queries["yaw"].to_numpy() - db["yaw"].to_numpy()[nearest])
    return nearest, np.abs(turn) < math.pi / 2


PIXEL_BANDS = ((0, 0), (1, 20), (21, 74), (75, 224 * 224))


def visibility(city: Path) -> dict:
    index = read_index(city / "data" / "images", "query")[["frame", "depth25d_pixels"]]
    out = {"queries": len(index), "bands": {}}
    right = {}
    for mode in ("depth25d", "depth25d_rerank"):
        table = pd.read_csv(city / "reports" / "queries" / f"drives_{mode}.csv")
        table = table.merge(index, left_on="query_frame", right_on="frame", validate="one_to_one")
        right[mode] = table.set_index("query_frame")["top1_true_distance_m"].le(5.0)
    pixels = index.set_index("frame")["depth25d_pixels"]
    for lo, hi in PIXEL_BANDS:
        band = pixels.between(lo, hi)
        recalls = {f"recall1_5m_{m}": round(float(r[band].mean()), 6) if band.any() else None
                   for m, r in right.items()}
        out["bands"][f"{lo}-{hi}"] = {"queries": int(band.sum()), "share": round(float(band.mean()), 6),
                                      **recalls}
    blank = pixels.eq(0)
    out["blank_share"] = round(float(blank.mean()), 6)
    out["ceiling_recall1_5m"] = {m: round(float((~blank).mean() + blank.mean() * r[blank].mean()), 6)
                                 for m, r in right.items()}
    return out


def descriptor_variants(city: Path, p: Params, names: list[str]) -> dict:
    images = city / "data" / "images"
    db, db_drive, queries, q_drive = drives_frames(images, p)
    _, facing = same_facing(queries, db)
    out = {"queries": len(queries), "facing_map_way": round(float(facing.mean()), 6), "variants": {}}
    tp = p.train
    for name in names:
        kinds, labels, epochs, mode = VARIANTS[name]
        frame_labels = labels_for(db, labels, tp.place_m)
        classes = sorted(set(frame_labels))
        x = np.concatenate([load_images(images / db_drive, db, k) for k in kinds])
        y = np.tile(np.searchsorted(classes, frame_labels), len(kinds))
        cfg = TrainConfig(tp.epochs * epochs, tp.batch_size, tp.learning_rate, tp.momentum, tp.seed,
                          tp.threads)
        t0 = time.perf_counter()
        model, _ = train_cnn(x, y, len(classes), cfg)
        train_s = time.perf_counter() - t0
        del x
        with tempfile.TemporaryDirectory() as tmp:
            model_file = Path(tmp) / "model.pt"
            save_model(model_file, model, classes, {})
            table, _ = localize_mode(mode, db, images / db_drive, queries, images / q_drive, model_file,
                                     p.localize)
        m = table_metrics(table)
        right = table["top1_true_distance_m"].to_numpy() <= 5.0
        out["variants"][name] = {
            "training_kinds": list(kinds), "labels": labels, "classes": len(classes),
            "epochs": cfg.epochs, "street_accuracy": m["street_accuracy"], "recall1_5m": m["recall1_5m"],
            "recall1_5m_facing_map_way": round(float(right[facing].mean()), 6),
            "recall1_5m_facing_other_way": round(float(right[~facing].mean()), 6),
            "train_seconds": round(train_s, 1)}
        print(name, json.dumps(out["variants"][name]), flush=True)
    return out


def median_depth(depth_m: np.ndarray, k: int) -> np.ndarray:
    """Each valid reading replaced by the median of the valid readings in its k × k window
    (0: no reading, left as it is)."""
    if k <= 1:
        return depth_m
    valid = np.where(depth_m > 0, depth_m, np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(valid, k // 2, constant_values=np.nan), (k, k))
    with warnings.catch_warnings():  # a window of no reading: its pixel is 0 and stays so
        warnings.simplefilter("ignore", RuntimeWarning)
        med = np.nanmedian(windows.reshape(*depth_m.shape, -1), axis=2)
    return np.where(depth_m > 0, med, 0.0)


def denoised_queries(city: Path, p: Params, windows: list[int]) -> dict:
    raw, images = city / "data" / "raw", city / "data" / "images"
    db, db_drive, queries, q_drive = drives_frames(images, p)
    specs = image_specs(p.images, json.loads((raw / q_drive / "sensors.json").read_text()))
    model_file = model_path(city / "models", "drives", MODES["depth25d"].source)
    out = {"queries": len(queries), "model": str(model_file), "windows": {}}
    for k in windows:
        with tempfile.TemporaryDirectory() as tmp:
            (Path(tmp) / "depth25d").mkdir()
            for frame in queries["frame"].astype(int):
                _, _, depth, _ = load_frame(raw / q_drive, frame, ("camera",))
                img = frame_images(None, None, median_depth(depth, k), specs, ("depth25d",))["depth25d"]
                write_rgb_png(Path(tmp) / "depth25d" / f"{frame:06d}.png", img)
            table, _ = localize_mode(MODES["depth25d"], db, images / db_drive, queries, Path(tmp), model_file,
                                     p.localize)
        m = table_metrics(table)
        out["windows"][k] = {"street_accuracy": m["street_accuracy"], "recall1_5m": m["recall1_5m"],
                             "med_m": m["med_m"]}
        print(k, json.dumps(out["windows"][k]), flush=True)
    return out


def icp_reach(city: Path, p: Params, n_queries: int, stride: int, threads: int) -> dict:
    raw, images = city / "data" / "raw", city / "data" / "images"
    db, db_drive, queries, q_drive = drives_frames(images, p)
    sensors = json.loads((raw / db_drive / "sensors.json").read_text())
    database, query = DriveFrames(db, raw / db_drive), DriveFrames(queries, raw / q_drive)
    spec = icp_spec("depth")
    nearest, facing = same_facing(queries, db)
    map_frames, q_frames = db["frame"].to_numpy(), queries["frame"].to_numpy()
    q_xy, map_xy = queries[["x", "y"]].to_numpy(), db[["x", "y"]].to_numpy()
    t0 = time.perf_counter()
    reg = register_at_matches(q_frames, map_frames[nearest], ~facing, database, query, spec, cloud="depth",
                              sensors=sensors, threads=threads)
    true_s = time.perf_counter() - t0
    accepted = reg["accepted"].astype(bool)
    err = np.hypot(reg["x"] - q_xy[:, 0], reg["y"] - q_xy[:, 1])
    out = {"queries": len(queries), "max_correction_m": spec.max_correction_m,
           "at_true_place": {"accepted_share": round(float(accepted.mean()), 6),
                             "accepted_within_5m_share": round(float((accepted & (err <= 5.0)).mean()), 6),
                             "median_fitness_accepted": round(float(np.median(reg["fitness"][accepted])), 4),
                             "seconds": round(true_s, 1)}}
    print("at_true_place", json.dumps(out["at_true_place"]), flush=True)
    if n_queries == 0:
        return out
    picked = np.unique(np.linspace(0, len(queries) - 1, n_queries).round().astype(int))
    cand = np.arange(0, len(db), stride)
    rows_q = np.repeat(picked, 2 * len(cand))
    rows_m = np.tile(np.concatenate([cand, cand]), len(picked))
    rows_t = np.tile(np.repeat([False, True], len(cand)), len(picked))
    t0 = time.perf_counter()
    reg = register_at_matches(q_frames[rows_q], map_frames[rows_m], rows_t, database, query, spec,
                              cloud="depth", sensors=sensors, threads=threads)
    exhaustive_s = time.perf_counter() - t0
    fit = np.where(reg["accepted"].astype(bool), reg["fitness"], -1.0).reshape(len(picked), -1)
    best = fit.argmax(1)
    any_accepted = fit.max(1) >= 0
    cand_m = rows_m.reshape(len(picked), -1)
    cand_err = np.hypot(map_xy[cand_m, 0] - q_xy[picked, None, 0], map_xy[cand_m, 1] - q_xy[picked, None, 1])
    best_err = cand_err[np.arange(len(picked)), best]
    right = any_accepted & (best_err <= 5.0)
    true_accepted = ((fit >= 0) & (cand_err <= 5.0)).any(1)
    out["exhaustive"] = {"queries": len(picked), "map_stride": stride, "registrations": len(rows_q),
                         "recall1_5m": round(float(right.mean()), 6),
                         "any_accepted_share": round(float(any_accepted.mean()), 6),
                         "true_place_accepted_share": round(float(true_accepted.mean()), 6),
                         "recall1_5m_where_true_place_accepted":
                             round(float(right[true_accepted].mean()), 6) if true_accepted.any() else None,
                         "seconds_per_registration": round(exhaustive_s / len(rows_q), 4)}
    print("exhaustive", json.dumps(out["exhaustive"]), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--city", type=Path, default=Path("."), help="a city's directory (params.yaml, data/)")
    ap.add_argument("--part", choices=("visibility", "descriptors", "denoise", "icp"), required=True)
    ap.add_argument("--variants", default=",".join(VARIANTS), help="descriptors: comma-separated, of "
                    + ", ".join(VARIANTS))
    ap.add_argument("--windows", default="1,5,9", help="denoise: median windows (pixels), comma-separated")
    ap.add_argument("--queries", type=int, default=60, help="icp: queries searched exhaustively (0: none)")
    ap.add_argument("--stride", type=int, default=2, help="icp: every this many map frames registered")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None,
                    help="also write the JSON into this file, under the part's name")
    args = ap.parse_args()
    p = load_params(args.city / "params.yaml")
    result = {"city": str(args.city), "part": args.part}
    if args.part == "visibility":
        result |= visibility(args.city)
    elif args.part == "descriptors":
        result |= descriptor_variants(args.city, p, args.variants.split(","))
    elif args.part == "denoise":
        result |= denoised_queries(args.city, p, [int(k) for k in args.windows.split(",")])
    else:
        result |= icp_reach(args.city, p, args.queries, args.stride, args.threads)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:  # one file per city, each part's result under its name
        args.out.parent.mkdir(parents=True, exist_ok=True)
        merged = json.loads(args.out.read_text()) if args.out.exists() else {}
        merged[args.part] = result
        args.out.write_text(json.dumps(dict(sorted(merged.items())), indent=2) + "\n")


if __name__ == "__main__":
    main()
