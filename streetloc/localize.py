"""The ``localize`` stage's logic: every mode under every protocol → per-query tables.

Modes (database images → query images, CNN):

* ``paper``: map LiDAR 2.5D → query IHS fusion, the CNN trained on LiDAR 2.5D
  (exactly the paper's description: one CNN, cross-modal matching).
* ``lidar``: LiDAR 2.5D → LiDAR 2.5D, the same CNN.
* ``rgbd``: IHS fusion → IHS fusion, the CNN trained on fusion images.
* ``depth25d``: LiDAR 2.5D cut to the camera's view → depth-to-2.5D of the
  query camera, the CNN trained on the cut LiDAR images (camera-only
  localization in a LiDAR map).
* ``oracle``: no images: the database frame nearest to the query's true
  position (the floor no retrieval method can beat on average).

With ``rotate_database`` the database also holds each map view as seen
facing the other way — the LiDAR 2.5D image turned by 180° (the 360° scan is
the same from either heading) and, for ``depth25d``, the LiDAR cut to a
backward-facing camera's view — so that a query driving a street in the
opposite direction finds its place; the match then also says the robot
faces the other way.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.cnn import extract_features, inference_network, load_model, set_deterministic
from streetloc.io import InputError, atomic_dir, atomic_write_text, tum_lines
from streetloc.knn import knn_search, vote_and_position
from streetloc.params import LocalizeParams, TrainParams
from streetloc.protocols import PROTOCOLS, protocol_frames
from streetloc.train import load_images, model_path, read_index

log = logging.getLogger("streetloc.localize")


@dataclass(frozen=True)
class Mode:
    source: str | None  # the CNN's training images (None: oracle)
    database: str | None
    database_back: str | None  # the database view facing the other way ("rot180": turn the image)
    query: str | None


MODES: dict[str, Mode] = {
    "paper": Mode("lidar25d", "lidar25d", None, "fusion"),
    "lidar": Mode("lidar25d", "lidar25d", "rot180", "lidar25d"),
    "rgbd": Mode("fusion", "fusion", None, "fusion"),
    "depth25d": Mode("lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d"),
    "oracle": Mode(None, None, None, None),
}


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2 * math.pi) - math.pi


def localize_mode(mode: Mode, db: pd.DataFrame, db_drive: str, queries: pd.DataFrame, q_drive: str,
                  images_dir: Path, model_file: Path | None, p: LocalizeParams) -> pd.DataFrame:
    """One mode under one protocol → the per-query table."""
    db_xy = db[["x", "y"]].to_numpy()
    db_yaw = db["yaw"].to_numpy()
    db_street = db["street"].to_numpy()
    db_frame = db["frame"].to_numpy()
    q_xy = queries[["x", "y"]].to_numpy()
    turned = np.zeros(len(db), bool)
    if mode.source is None:  # oracle: nearest by true position
        dist, idx = knn_search(db_xy, q_xy, p.k)
    else:
        model, _, _ = load_model(model_file)
        net = inference_network(model)
        db_imgs = load_images(images_dir, db_drive, db, mode.database)
        feats = [extract_features(model, db_imgs, p.feature_layer, p.batch_size, net)]
        if p.rotate_database and mode.database_back is not None:
            back = (np.ascontiguousarray(db_imgs[:, ::-1, ::-1]) if mode.database_back == "rot180"
                    else load_images(images_dir, db_drive, db, mode.database_back))
            feats.append(extract_features(model, back, p.feature_layer, p.batch_size, net))
            db_xy, db_street, db_frame = np.tile(db_xy, (2, 1)), np.tile(db_street, 2), np.tile(db_frame, 2)
            db_yaw = np.concatenate([db_yaw, _wrap(db_yaw + math.pi)])
            turned = np.concatenate([turned, np.ones(len(db), bool)])
        q_imgs = load_images(images_dir, q_drive, queries, mode.query)
        q_feats = extract_features(model, q_imgs, p.feature_layer, p.batch_size, net)
        dist, idx = knn_search(np.concatenate(feats), q_feats, p.k, p.pca_dims)
    classes = np.unique(db["street"].to_numpy())
    pred_street, pred_xy, shares = vote_and_position(dist, idx, db_street, db_xy, classes)
    top = idx[:, 0]
    out = pd.DataFrame({
        "query_frame": queries["frame"].to_numpy(),
        "true_street": queries["street"].to_numpy(),
        "pred_street": pred_street,
        "true_x": q_xy[:, 0], "true_y": q_xy[:, 1],
        "pred_x": pred_xy[:, 0], "pred_y": pred_xy[:, 1],
        "error_m": np.linalg.norm(pred_xy - q_xy, axis=1),
        "top1_frame": db_frame[top],
        "top1_turned": turned[top].astype(int),
        "top1_yaw": db_yaw[top],
        "top1_true_distance_m": np.linalg.norm(db_xy[top] - q_xy, axis=1),
        "neighbour_frames": [" ".join(map(str, db_frame[row])) for row in idx],
        "neighbour_feature_distances": [" ".join(f"{d:.4f}" for d in row) for row in dist],
    })
    for c, street in enumerate(classes):
        out[f"vote_street_{street}"] = shares[:, c]
    return out


def trajectory_tum(table: pd.DataFrame, query_poses: pd.DataFrame, db_poses: pd.DataFrame) -> str:
    """Estimated positions as a TUM trajectory, on the query drive's timestamps.

    Orientation: the top-1 database frame's, turned by 180° about z when the match was a
    turned-round view; height: that frame's.
    """
    q = query_poses.set_index("frame").loc[table["query_frame"]]
    d = db_poses.set_index("frame").loc[table["top1_frame"]]
    yaw = table["top1_yaw"].to_numpy()
    quat = np.column_stack([np.zeros(len(yaw)), np.zeros(len(yaw)), np.sin(yaw / 2), np.cos(yaw / 2)])
    xyz = np.column_stack([table["pred_x"], table["pred_y"], d["z"].to_numpy()])
    return "# timestamp tx ty tz qx qy qz qw\n" + tum_lines(q["time_s"].to_numpy(), xyz, quat)


def run_localize_stage(p: LocalizeParams, tp: TrainParams, raw_dir: Path, images_dir: Path,
                       models_dir: Path, queries_dir: Path, trajectories_dir: Path) -> None:
    set_deterministic(tp.seed, tp.threads)
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    poses = {}
    for drive in ("map", "query"):
        path = raw_dir / drive / "poses.csv"
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
        poses[drive] = pd.read_csv(path)
    with atomic_dir(queries_dir) as tmp_q, atomic_dir(trajectories_dir) as tmp_t:
        for protocol in PROTOCOLS:
            db, db_drive, queries, q_drive = protocol_frames(protocol, map_index, query_index,
                                                             tp.split_train_fraction, tp.split_seed)
            for name, mode in MODES.items():
                model_file = model_path(models_dir, protocol, mode.source) if mode.source else None
                if model_file is not None and not model_file.is_file():
                    raise InputError(f"{model_file}: missing (run the train stage first)")
                table = localize_mode(mode, db, db_drive, queries, q_drive, images_dir, model_file, p)
                atomic_write_text(tmp_q / f"{protocol}_{name}.csv",
                                  table.to_csv(index=False, float_format="%.6f"))
                acc = (table["pred_street"] == table["true_street"]).mean()
                log.info("%s / %s: %d queries, street accuracy %.3f, mean error %.2f m", protocol, name,
                         len(table), acc, table["error_m"].mean())
                if protocol == "drives":
                    atomic_write_text(tmp_t / f"{name}.tum",
                                      trajectory_tum(table, poses[q_drive], poses[db_drive]))
