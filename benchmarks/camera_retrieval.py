"""A camera-only place descriptor trained for retrieval, measured before it becomes a mode
(prints figures and writes a JSON; not a test).

The camera-only mode of the pipeline (``depth25d``) matches the query camera's depth, sampled
at the LiDAR's beams and made a 2.5D image, against the map's LiDAR scans cut to the camera's
view (``lidar25d_fov`` wedges, facing each way and turned by ``images.fov_yaw_offsets_deg``),
with the features of the street classifier of Table I trained on those wedges. Here the same
database and queries are embedded by a descriptor trained for retrieval on the map drive
alone, cross-modal as the field trains camera-to-LiDAR place recognition: the anchors are the
map camera's own depth-2.5D views (``ViewKind(database=False)``: never a positive or a
negative), their positives the map's wedges within ``retrieval.positive_m`` facing the same
way, their negatives the wedges beyond ``retrieval.negative_m``, hard negatives mined
(``streetloc.cnn.retrieval.train_place_descriptor``, the trainer of ``lidar_retrieval``). The
wedges are anchors too, as in ``lidar_retrieval``. The query drive never enters training.

    python benchmarks/camera_retrieval.py [--images data/images] [--epochs 3] \\
        [--out reports/benchmarks/camera_retrieval.json]

run after ``dvc repro images``; it reads ``params.yaml``'s ``retrieval``, ``localize`` and
``train.threads``. It reports, one frame at a time on the ``drives`` protocol (K = 1): street
accuracy, Recall@1 within 5 m and MED, beside the ``depth25d`` figures of
``reports/metrics.json``; and the training's seconds per epoch.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import yaml

from streetloc.cnn.retrieval import DriveViews, ViewKind, save_descriptor, train_place_descriptor
from streetloc.cnn.training_images import MemoryImages
from streetloc.config.params import params_from_dict, params_to_dict
from streetloc.evaluation.tables import table_metrics
from streetloc.imaging.image_files import load_images, read_index
from streetloc.imaging.kinds import FOV_KINDS, split_turned_view
from streetloc.pipeline.train_retrieval import retrieval_config
from streetloc.place.localizer import match_mode
from streetloc.place.matches import vote_table
from streetloc.place.modes import Mode

# The camera-only retrieval mode: depth25d's database and queries, a retrieval descriptor's features.
CAMERA_RETRIEVAL = Mode("retrieval", "lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d",
                        turned_views=True)


def camera_training_views(drive_dir: Path, rows, turned_wedges: bool) -> DriveViews:
    """The map drive's training views: its camera's depth-2.5D images (anchors only) and its
    LiDAR wedges facing each way (the database's views), with ``turned_wedges`` their turns by
    ``images.fov_yaw_offsets_deg`` too. An epoch draws each frame's anchor from one kind of
    view at random, so without the turns a third of the anchors are the camera's (with them,
    one in eleven at the default four turns)."""
    wedge_kinds = [k for k in rows.columns if split_turned_view(k)[0] in FOV_KINDS
                   and (turned_wedges or split_turned_view(k)[1] == 0.0)]
    kinds = ["depth25d"] + wedge_kinds
    stores = tuple(MemoryImages(load_images(drive_dir, rows, k)) for k in kinds)
    views = [ViewKind(0, database=False)]
    views += [ViewKind(i + 1, turned=split_turned_view(k)[0] == "lidar25d_fov_back")
              for i, k in enumerate(wedge_kinds)]
    return DriveViews(stores, tuple(views))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--images", type=Path, default=Path("data/images"))
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--metrics", type=Path, default=Path("reports/metrics.json"))
    ap.add_argument("--epochs", type=int, default=None, help="default: retrieval.epochs")
    ap.add_argument("--train-turned-wedges", action="store_true",
                    help="train on the turned wedges too (the database holds them either way)")
    ap.add_argument("--out", type=Path, default=Path("reports/benchmarks/camera_retrieval.json"))
    args = ap.parse_args()
    params = params_from_dict(yaml.safe_load(args.params.read_text()))
    p = params.retrieval
    if args.epochs is not None:
        p = p.model_copy(update={"epochs": args.epochs})
    cfg = retrieval_config(p, params.train.threads)
    db, queries = read_index(args.images, "map"), read_index(args.images, "query")

    t0 = time.perf_counter()
    views = camera_training_views(args.images / "map", db, args.train_turned_wedges)
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    model, curve = train_place_descriptor(views, db[["x", "y"]].to_numpy(), cfg, progress="camera retrieval")
    t_train = time.perf_counter() - t0
    n_kinds = len(views.kinds)
    del views  # the training images: memory for the database's
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "camera_retrieval.pt"
        save_descriptor(path, model, cfg, {"source": "lidar25d_fov+depth25d"})
        t0 = time.perf_counter()
        matches, _ = match_mode(CAMERA_RETRIEVAL, db, args.images / "map", queries, args.images / "query",
                                path, params.localize)
        t_match = time.perf_counter() - t0
    ours = table_metrics(vote_table(matches, 1))
    keys = ("street_accuracy", "recall1_5m", "recall1_10m", "med_m", "success_2m")
    result = {
        "camera_retrieval": {k: ours[k] for k in keys},
        "depth25d": {k: v for k, v in json.loads(args.metrics.read_text())["drives"]["depth25d"].items()
                     if k in keys} if args.metrics.is_file() else None,
        "map_frames": len(db), "queries": len(queries), "database_views": len(matches["row_x"]),
        "training": {"epochs": p.epochs, "turned_wedges": args.train_turned_wedges,
                     "view_kinds": n_kinds, "iterations": len(curve), "final_loss": curve[-1]["loss"],
                     "seconds": round(t_train, 1), "seconds_per_epoch": round(t_train / p.epochs, 1),
                     "loading_images_s": round(t_load, 1)},
        "match_s": round(t_match, 1), "retrieval": params_to_dict(p), "threads": params.train.threads,
    }
    print(json.dumps(result, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
