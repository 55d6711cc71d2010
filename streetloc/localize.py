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
faces the other way. With ``thinned_views`` the ``lidar`` database also holds
each map view thinned as fog thins a scan (``images.thinned_mor_m``): in fog the
far returns are lost, and a clear view of the right place then looks less like
the query than a thinned one does. For ``depth25d`` (and ``depth25d_dense``) the
database also holds the map's wedges with the camera turned by each yaw the images stage
cut them at (``images.fov_yaw_offsets_deg``, both facings): a camera's narrow view of a
place changes with the robot's heading there, which a 360° scan does not; the match's
yaw then includes the turn.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import pandas as pd

from streetloc.cnn import (
    extract_features,
    inference_network,
    load_model,
    return_freed_memory,
    set_deterministic,
)
from streetloc.depth25d import CameraModel, depth_to_points
from streetloc.dror import dror_keep_mask
from streetloc.images import kind_sensor, lidar_height_m, split_turned_view
from streetloc.io import (
    InputError,
    atomic_dir,
    atomic_write_npz,
    atomic_write_text,
    read_depth_png,
    read_npz,
    read_pcd,
    tum_lines,
)
from streetloc.knn import (
    FeatureIndex,
    IndexSpec,
    build_index,
    load_index,
    query_index,
    save_index,
    vote_and_position,
)
from streetloc.params import LocalizeParams, TrainParams
from streetloc.protocols import PROTOCOLS, protocol_frames
from streetloc.refine import (
    IcpSpec,
    icp_relative_pose,
    icp_spec,
    icp_target,
    plausible_registration,
    refine_pose,
    yaw_matrix,
)
from streetloc.scancontext import ScanContextIndex, ScanContextSpec, scan_context
from streetloc.train import load_images, model_path, read_index

log = logging.getLogger("streetloc.localize")


@dataclass(frozen=True)
class Mode:
    kind: str  # "cnn" | "oracle" | "pixels" | "scancontext" | "icp"
    source: str | None = None  # the CNN's training images
    database: str | None = None
    database_back: str | None = None  # the database view facing the other way ("rot180": turn the image)
    query: str | None = None
    thinned: str | None = None  # fog-thinned database views (with localize.thinned_views)
    refines: str | None = None  # icp: the mode whose answers it refines
    cloud: str | None = None  # icp: the query's point cloud, "lidar" (scan) or "depth" (camera)
    turned_views: bool = False  # database also holds the wedges turned by the images' yaw offsets


MODES: dict[str, Mode] = {
    "paper": Mode("cnn", "lidar25d", "lidar25d", None, "fusion"),
    "lidar": Mode("cnn", "lidar25d", "lidar25d", "rot180", "lidar25d", "lidar25d_thinned"),
    "rgbd": Mode("cnn", "fusion", "fusion", None, "fusion"),
    "depth25d": Mode("cnn", "lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d",
                     turned_views=True),
    "depth25d_dense": Mode("cnn", "lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d_dense",
                           turned_views=True),
    "oracle": Mode("oracle"),
    # Baselines: raw pixels (no CNN), Scan Context on the scans, and ICP refinement of `lidar`.
    "pixels": Mode("pixels", None, "lidar25d", "rot180", "lidar25d"),
    "scancontext": Mode("scancontext"),
    "lidar_icp": Mode("icp", refines="lidar", cloud="lidar"),
    # The camera's depth cloud registered against the matched map scan: camera-only ICP.
    "depth25d_icp": Mode("icp", refines="depth25d", cloud="depth"),
}
# The modes whose K nearest views the ``track`` stage filters over a drive.
DISTANCE_MODES = ("paper", "lidar", "rgbd", "depth25d", "scancontext", "pixels")
# ... and the ICP modes that refine their tracked estimates.
TRACKED_MODES = DISTANCE_MODES + tuple(n for n, m in MODES.items() if m.kind == "icp")
ICP_TARGETS = "icp_targets"  # ``<protocol>_icp_targets.npz``: the map scans as ICP targets
PIXELS_SIZE = 56  # the `pixels` baseline's downsampled image side


def query_sensor(name: str) -> str:
    """The query-drive recording a mode reads: ``lidar``, ``camera`` or only the ``poses``."""
    mode = MODES[name]
    if mode.kind == "icp":
        return "camera" if mode.cloud == "depth" else "lidar"
    if mode.kind == "scancontext":
        return "lidar"
    if mode.kind == "oracle":
        return "poses"
    return kind_sensor(mode.query)


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped to [−π, π)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class Block(NamedTuple):
    """One block of database views: every map frame's image of ``kind``."""

    kind: str
    turned: bool  # seen facing the other way (a query driving the street the other way)
    yaw_deg: float = 0.0  # the camera turned by this much (left positive) from the map's heading


def database_blocks(mode: Mode, p: LocalizeParams, kinds: Iterable[str] = ()) -> list[Block]:
    """The database's blocks of views, in order. ``kinds``: the image kinds the map has (its
    ``index.csv`` columns); a mode with ``turned_views`` adds every turned wedge of its
    database views among them, after the unturned ones."""
    blocks = []
    for kind in [mode.database] + ([mode.thinned] if p.thinned_views and mode.thinned else []):
        blocks.append(Block(kind, False))
        if p.rotate_database and mode.database_back is not None:
            blocks.append(Block(kind if mode.database_back == "rot180" else mode.database_back, True))
    if mode.turned_views:  # the wedge kinds facing each way, and whether that is turned round
        facing = {mode.database: False}
        if p.rotate_database and mode.database_back not in (None, "rot180"):
            facing[mode.database_back] = True
        for kind in kinds:
            base, yaw_deg = split_turned_view(kind)
            if yaw_deg and base in facing:
                blocks.append(Block(kind, facing[base], yaw_deg))
    return blocks


def _turned_database(db: pd.DataFrame, blocks: list[Block]) -> tuple:
    """Database row arrays, one copy of the map frames per block of views."""
    reps = len(blocks)
    xy = np.tile(db[["x", "y"]].to_numpy(), (reps, 1))
    yaw = db["yaw"].to_numpy()
    yaw = np.concatenate([wrap_angles(yaw + (math.pi if b.turned else 0.0) + math.radians(b.yaw_deg))
                          if b.turned or b.yaw_deg else yaw for b in blocks])
    turned = np.repeat(np.array([b.turned for b in blocks], dtype=bool), len(db))
    return (xy, yaw, np.tile(db["street"].to_numpy(), reps), np.tile(db["frame"].to_numpy(), reps),
            turned)


# Image kinds that are mostly empty (2.5D rasters of points: 0.1-2 % of the pixels occupied),
# whose features the CNN computes over the occupied pixels and where they reach only
# (streetloc.cnn.SparseInputNetwork).
SPARSE_KINDS = frozenset({"lidar25d", "lidar25d_thinned", "lidar25d_fov", "lidar25d_fov_back", "depth25d",
                          "depth25d_dense"})


def is_sparse_kind(kind: str) -> bool:
    """Whether an image kind (a turned wedge included) is one of :data:`SPARSE_KINDS`."""
    return split_turned_view(kind)[0] in SPARSE_KINDS


def _embedder(mode: Mode, model_file: Path | None, p: LocalizeParams):
    """The function from (images, their kind) to the mode's feature rows."""
    if mode.kind == "pixels":
        def embed(imgs: np.ndarray, kind: str) -> np.ndarray:
            return np.stack([cv2.resize(im, (PIXELS_SIZE, PIXELS_SIZE), interpolation=cv2.INTER_AREA)
                             for im in imgs]).reshape(len(imgs), -1).astype(np.float32)
        return embed
    model, _, _ = load_model(model_file)
    nets: dict[bool, object] = {}

    def embed(imgs: np.ndarray, kind: str) -> np.ndarray:
        sparse = is_sparse_kind(kind)
        if sparse not in nets:
            nets[sparse] = inference_network(model, sparse_input=sparse)
        return extract_features(model, imgs, p.feature_layer, p.batch_size, nets[sparse], sparse_input=sparse)
    return embed


def index_spec(p: LocalizeParams) -> IndexSpec:
    return IndexSpec(p.index, p.hnsw_m, p.hnsw_ef_construction, p.hnsw_ef_search)


def _database_recipe(mode: Mode, model_file: Path | None, blocks: list[Block]) -> tuple:
    """What a database index is a function of, given one database and ``localize`` params: the
    embedding (its kind and model file) and the blocks of views. Modes with the same recipe
    (``depth25d`` and ``depth25d_dense``: the same map wedges, model and blocks; only their
    queries differ) have the same index, bit for bit."""
    return mode.kind, None if model_file is None else str(model_file), tuple(blocks)


def database_index(mode: Mode, db: pd.DataFrame, db_images: Path, embed, p: LocalizeParams) -> FeatureIndex:
    """The K-NN index over the mode's database views, block after block (``database_blocks``)."""
    if mode.kind == "oracle":  # nearest by true position
        return build_index(db[["x", "y"]].to_numpy(), p.k, 0)  # exact: it is the floor
    blocks = database_blocks(mode, p, db.columns)
    feats = None
    for b, (kind, turned, _) in enumerate(blocks):
        flip = turned and mode.database_back == "rot180"  # the 360° scan seen from the other heading
        block = embed_images(embed, db_images, db, kind, p.batch_size, flip)
        if feats is None:
            feats = np.empty((len(blocks) * len(db), block.shape[1]), np.float32)
        feats[b * len(db):(b + 1) * len(db)] = block
    # The track stage reads each query's track_neighbours nearest views, the vote its k.
    return build_index(feats, max(p.k, p.track_neighbours), p.pca_dims, spec=index_spec(p))


# Images read and embedded at a time (memory: a city's drive is thousands of images).
EMBED_IMAGES = 256


def embed_images(embed, drive_dir: Path, rows: pd.DataFrame, kind: str, batch_size: int,
                 flip: bool = False) -> np.ndarray:
    """The feature rows of the rows' images of ``kind``, read a few hundred at a time; in
    whole multiples of the features' ``batch_size``, so the batches, and the bits, are those
    of one call over all images. ``flip``: each image turned by 180°."""
    chunk = batch_size * max(1, EMBED_IMAGES // batch_size)
    parts = []
    for start in range(0, max(len(rows), 1), chunk):
        imgs = load_images(drive_dir, rows.iloc[start:start + chunk], kind)
        if flip:
            imgs = np.ascontiguousarray(imgs[:, ::-1, ::-1])
        parts.append(embed(imgs, kind))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def result_table(queries: pd.DataFrame, classes: np.ndarray, pred_street: np.ndarray, pred_xy: np.ndarray,
                 pred_yaw: np.ndarray, shares: np.ndarray, top_frame: np.ndarray, top_turned: np.ndarray,
                 top_xy: np.ndarray, neighbour_frames: list[str], neighbour_dists: list[str]) -> pd.DataFrame:
    """The per-query table every mode writes."""
    q_xy = queries[["x", "y"]].to_numpy()
    out = pd.DataFrame({
        "query_frame": queries["frame"].to_numpy(),
        "true_street": queries["street"].to_numpy(),
        "pred_street": pred_street,
        "true_x": q_xy[:, 0], "true_y": q_xy[:, 1],
        "pred_x": pred_xy[:, 0], "pred_y": pred_xy[:, 1],
        "error_m": np.linalg.norm(pred_xy - q_xy, axis=1),
        "pred_yaw": pred_yaw,
        "yaw_error_deg": np.degrees(np.abs(wrap_angles(pred_yaw - queries["yaw"].to_numpy()))),
        "top1_frame": top_frame,
        "top1_turned": top_turned.astype(int),
        "top1_true_distance_m": np.linalg.norm(top_xy - q_xy, axis=1),
        "neighbour_frames": neighbour_frames,
        "neighbour_feature_distances": neighbour_dists,
    })
    for c, street in enumerate(classes):
        out[f"vote_street_{street}"] = shares[:, c]
    return out


def neighbour_views(dist: np.ndarray, idx: np.ndarray, n_frames: int, turned_blocks: list[bool]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Database rows → the track filter's views (``streetloc.track.MapViews``: map row ``i``,
    turned round or not), each view once with its smallest distance, ``-1`` padded."""
    turned = np.asarray(turned_blocks, dtype=np.int64)[idx // n_frames]
    views = turned * n_frames + idx % n_frames
    out_v = np.full(views.shape, -1, np.int64)
    out_d = np.full(views.shape, np.inf, np.float32)
    for q in range(len(views)):
        _, first = np.unique(views[q], return_index=True)  # distances ascend: the first is the least
        first = np.sort(first)
        out_v[q, :len(first)], out_d[q, :len(first)] = views[q, first], dist[q, first]
    return out_v, out_d


def localize_mode(mode: Mode, db: pd.DataFrame, db_images: Path, queries: pd.DataFrame, q_images: Path,
                  model_file: Path | None, p: LocalizeParams, index_file: Path | None = None,
                  reuse_index: bool = False, built: dict | None = None
                  ) -> tuple[pd.DataFrame, tuple[np.ndarray, np.ndarray] | None]:
    """A retrieval mode (CNN, pixels or oracle) under one protocol → the per-query table, and
    (CNN and pixels) each query's ``localize.track_neighbours`` nearest views and distances
    (:func:`neighbour_views`).

    With ``index_file`` the database index is saved there, or, with ``reuse_index``, read
    from there instead of being rebuilt from the map images. ``built`` (a dict, kept by the
    caller across modes of one database) holds the last database index built, under its
    recipe (:func:`_database_recipe`): a mode with the same recipe takes it as it is.
    """
    embed = _embedder(mode, model_file, p) if mode.kind != "oracle" else None
    blocks = [Block("", False)] if mode.kind == "oracle" else database_blocks(mode, p, db.columns)
    recipe = _database_recipe(mode, model_file, blocks)
    if reuse_index and index_file is not None:
        index = load_index(index_file, index_spec(p))
    elif built is not None and recipe in built:
        index = built[recipe]
    else:
        index = database_index(mode, db, db_images, embed, p)
        if built is not None:
            built.clear()  # one index kept: the modes sharing a database come one after the other
            built[recipe] = index
    if index_file is not None and not reuse_index:
        save_index(index, index_file)
    turned_blocks = [b.turned for b in blocks]
    if len(blocks) * len(db) != len(index.data):
        raise InputError(f"{index_file}: {len(index.data)} rows do not match the {len(db)} database frames")
    db_xy, db_yaw, db_street, db_frame, turned = _turned_database(db, blocks)
    q_feats = (queries[["x", "y"]].to_numpy() if mode.kind == "oracle"
               else embed_images(embed, q_images, queries, mode.query, p.batch_size))
    dist_all, idx_all = query_index(index, q_feats)
    dist, idx = dist_all[:, :p.k], idx_all[:, :p.k]
    classes = np.unique(db["street"].to_numpy())
    pred_street, pred_xy, shares = vote_and_position(dist, idx, db_street, db_xy, classes)
    top = idx[:, 0]
    table = result_table(queries, classes, pred_street, pred_xy, db_yaw[top], shares, db_frame[top],
                         turned[top], db_xy[top], [" ".join(map(str, db_frame[row])) for row in idx],
                         [" ".join(f"{d:.4f}" for d in row) for row in dist])
    near = None if mode.kind == "oracle" else neighbour_views(dist_all, idx_all, len(db), turned_blocks)
    return table, near


def localize_scancontext(db: pd.DataFrame, db_raw: Path, queries: pd.DataFrame, q_raw: Path,
                         sensor_height_m: float, spec: ScanContextSpec, descriptors_file: Path | None = None,
                         reuse: bool = False) -> tuple[pd.DataFrame, tuple[np.ndarray, np.ndarray]]:
    """Scan Context retrieval: the best candidate's position; its yaw plus the column shift's.
    Also every candidate as a view (turned round when its shift is over 90°) with its distance.

    The map's descriptors are saved to ``descriptors_file`` (or read from it with ``reuse``)."""
    def describe(drive_dir: Path, rows: pd.DataFrame) -> np.ndarray:
        return np.stack([scan_context(read_pcd(drive_dir / "lidar" / f"{int(f):06d}.pcd"),
                                      sensor_height_m, spec) for f in rows["frame"]])
    if reuse and descriptors_file is not None:
        descriptors = read_npz(descriptors_file, "descriptors").get("descriptors")
        if descriptors is None or len(descriptors) != len(db):
            raise InputError(f"{descriptors_file}: {0 if descriptors is None else len(descriptors)} "
                             f"descriptors for {len(db)} map frames")
    else:
        descriptors = describe(db_raw, db)
        if descriptors_file is not None:
            atomic_write_npz(descriptors_file, descriptors=descriptors)
    index = ScanContextIndex(descriptors, spec)
    ranked = [index.query_candidates(d) for d in describe(q_raw, queries)]  # best first
    top = np.array([r[0][0] for r in ranked])
    top_dist = np.array([r[1][0] for r in ranked])
    top_yaw = np.array([r[2][0] for r in ranked])
    classes = np.unique(db["street"].to_numpy())
    pred_street = db["street"].to_numpy()[top]
    db_xy = db[["x", "y"]].to_numpy()
    pred_yaw = wrap_angles(db["yaw"].to_numpy()[top] + top_yaw)
    shares = (pred_street[:, None] == classes[None, :]).astype(float)
    frames = db["frame"].to_numpy()[top]
    table = result_table(queries, classes, pred_street, db_xy[top], pred_yaw, shares, frames,
                         np.abs(top_yaw) > math.pi / 2, db_xy[top],
                         [str(f) for f in frames], [f"{d:.4f}" for d in top_dist])
    k = max(len(r[0]) for r in ranked) if ranked else 0
    views = np.full((len(ranked), k), -1, np.int64)
    dists = np.full((len(ranked), k), np.inf, np.float32)
    for q, (cand, dist, yaw) in enumerate(ranked):
        views[q, :len(cand)] = np.where(np.abs(yaw) > math.pi / 2, len(db), 0) + cand
        dists[q, :len(cand)] = dist
    return table, (views, dists)


def map_icp_targets(db: pd.DataFrame, db_raw: Path, frames: np.ndarray, spec: IcpSpec,
                    targets_file: Path | None = None, reuse: bool = False) -> dict[int, tuple]:
    """The ICP targets (:func:`streetloc.refine.icp_target`) of the database ``frames``.

    With ``targets_file`` the targets of every database frame are made and saved there (or,
    with ``reuse``, read from there: every query drive refines against the same map)."""
    if reuse and targets_file is not None:
        z = read_npz(targets_file, "ICP targets")
        if not {"frames", "offsets", "points", "normals"} <= set(z) or len(z["frames"]) != len(db):
            raise InputError(f"{targets_file}: missing or corrupt ICP targets (not one per map frame)")
        o = z["offsets"]
        return {int(f): (z["points"][o[i]:o[i + 1]], z["normals"][o[i]:o[i + 1]])
                for i, f in enumerate(z["frames"])}
    wanted = db["frame"].to_numpy() if targets_file is not None else np.unique(frames)
    targets = {int(f): icp_target(read_pcd(db_raw / "lidar" / f"{int(f):06d}.pcd"), spec) for f in wanted}
    if targets_file is not None:
        sizes = [len(targets[int(f)][0]) for f in wanted]
        atomic_write_npz(targets_file, frames=np.asarray(wanted, np.int64),
                         offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                         points=np.concatenate([targets[int(f)][0] for f in wanted]),
                         normals=np.concatenate([targets[int(f)][1] for f in wanted]))
    return targets


def query_cloud(q_raw: Path, frame: int, cloud: str, camera: CameraModel | None, max_range_m: float,
                dror_azimuth_deg: float | None = None, min_z_m: float | None = None) -> np.ndarray:
    """A query frame's points in the LiDAR frame: its scan (de-noised by DROR at that azimuth
    step where one is given), or its depth image back-projected (every second pixel) within
    the LiDAR's range; only points above ``min_z_m`` (LiDAR frame) where given."""
    if cloud == "lidar":
        pts = read_pcd(q_raw / "lidar" / f"{frame:06d}.pcd")
        if dror_azimuth_deg is not None:
            pts = pts[dror_keep_mask(pts, azimuth_angle_deg=dror_azimuth_deg)]
    else:
        grid, valid = depth_to_points(read_depth_png(q_raw / "depth" / f"{frame:06d}.png"), camera, 2)
        pts = grid[valid]
        pts = pts[np.linalg.norm(pts, axis=1) <= max_range_m]
    return pts if min_z_m is None else pts[pts[:, 2] > min_z_m]


class QueryRegistration:
    """Point-to-plane ICP of one query drive's frames against the map's saved scans.

    :meth:`register` aligns a query frame's ``cloud`` (:func:`query_cloud`) with a map frame's
    target from an initial relative pose; :meth:`world_pose` turns the result into a world
    pose. The tracked ICP modes (:mod:`streetloc.icptrack`) register each frame at a guess of
    their own, :func:`refine_with_icp` at the match."""

    def __init__(self, db: pd.DataFrame, q_raw: Path, spec: IcpSpec, targets: dict[int, tuple],
                 cloud: str = "lidar", sensors: dict | None = None) -> None:
        self.spec, self.targets, self.cloud, self.q_raw = spec, targets, cloud, q_raw
        self._last: tuple[int, np.ndarray] | None = None  # (frame, its cloud)
        self.db_by_frame = db.set_index("frame")
        self.camera = CameraModel.from_sensors(sensors) if cloud == "depth" else None
        self.max_range = sensors["lidar"]["max_range_m"] if sensors is not None else math.inf
        self.dror_azimuth = None
        if spec.dror_query and cloud == "lidar":
            self.dror_azimuth = 360.0 / sensors["lidar"]["azimuth_steps"] if sensors is not None else 1.0
        self.min_z = None
        if spec.min_height_m is not None and sensors is not None:
            # Level ground under the sensor (the city's roads are flat; the robot barely tilts).
            self.min_z = spec.min_height_m - lidar_height_m(sensors)

    def query_points(self, query_frame: int) -> np.ndarray:
        # The last frame's cloud is kept: a tracked frame is often registered twice in a row
        # (from the odometry's prediction, then at the filter's match), and reading and
        # de-noising its scan costs more than one registration.
        if self._last is None or self._last[0] != query_frame:
            self._last = query_frame, query_cloud(self.q_raw, query_frame, self.cloud, self.camera,
                                                  self.max_range, self.dror_azimuth, self.min_z)
        return self._last[1]

    def register(self, query_frame: int, map_frame: int, init: np.ndarray) -> tuple[np.ndarray, float] | None:
        """(relative pose, fitness) of the query in the map frame's sensor frame, or None when
        the query cloud has nothing to register (a blank depth image)."""
        q_pts = self.query_points(query_frame)
        if len(q_pts) < 3:
            return None
        return icp_relative_pose(q_pts, self.targets[map_frame], init, self.spec)

    def world_pose(self, map_frame: int, rel: np.ndarray) -> tuple[np.ndarray, float]:
        row = self.db_by_frame.loc[map_frame]
        return refine_pose(np.array([row["x"], row["y"]]), float(row["yaw"]), rel)


def run_in_threads(fn: Callable[[Sequence], list], blocks: Sequence[Sequence], threads: int) -> list:
    """``fn`` of each block, ``threads`` at a time, the results concatenated in block order.

    For registrations: Open3D releases the interpreter lock while it registers, and each
    registration runs on one thread of its own (``streetloc.refine``), so a registration's
    result does not depend on what runs beside it (tests/test_pipeline.py: the ICP tables
    with one, two and three threads are the same bytes)."""
    if threads <= 1 or len(blocks) <= 1:
        return [r for block in blocks for r in fn(block)]
    with ThreadPoolExecutor(threads) as pool:
        return [r for part in pool.map(fn, blocks) for r in part]


def contiguous_blocks(n: int, parts: int) -> list[range]:
    """``0 … n−1`` cut into ``parts`` contiguous ranges of near-equal length (none empty)."""
    edges = np.linspace(0, n, max(1, min(parts, n)) + 1).round().astype(int)
    return [range(a, b) for a, b in itertools.pairwise(edges) if b > a]


def refine_with_icp(table: pd.DataFrame, db: pd.DataFrame, db_raw: Path, queries: pd.DataFrame,
                    q_raw: Path, spec: IcpSpec, targets_file: Path | None = None,
                    reuse: bool = False, cloud: str = "lidar", sensors: dict | None = None,
                    threads: int = 1) -> pd.DataFrame:
    """A mode's estimates refined by point-to-plane ICP of the query's ``cloud`` (its LiDAR
    scan, or its camera's depth cloud: :func:`query_cloud`) against the top-1 map scan,
    initialised from the match (turned round by 180° when the match was a turned view)
    (the map's targets saved to or read from ``targets_file``: :func:`map_icp_targets`).
    A registration that fails :func:`streetloc.refine.plausible_registration` (or a cloud with
    nothing to register) keeps the mode's own estimate (``icp_accepted`` 0). The queries are
    registered ``threads`` blocks at a time (the same table whatever ``threads``)."""
    out = table.copy()
    targets = map_icp_targets(db, db_raw, table["top1_frame"].to_numpy(), spec, targets_file, reuse)
    rows = list(zip(table["query_frame"], table["top1_frame"], table["top1_turned"],
                    table[["pred_x", "pred_y", "pred_yaw"]].to_numpy()))

    def refine_block(block: range) -> list[tuple[float, float, float, float, int]]:
        registration = QueryRegistration(db, q_raw, spec, targets, cloud, sensors)  # one per thread
        refined = []
        for qf, mf, turned, own in (rows[i] for i in block):
            fit, keep = 0.0, False
            result = registration.register(int(qf), int(mf), yaw_matrix(math.pi if turned else 0.0))
            if result is not None:
                rel, fit = result
                keep = plausible_registration(rel, fit, spec)
            if keep:
                xy, yaw = registration.world_pose(int(mf), rel)
            else:
                xy, yaw = own[:2], float(own[2])
            refined.append((float(xy[0]), float(xy[1]), yaw, fit, int(keep)))
        return refined

    refined = run_in_threads(refine_block, contiguous_blocks(len(rows), threads), threads)
    xs, ys, yaws, fitness, accepted = (list(c) for c in zip(*refined)) if refined else ([],) * 5
    out["pred_x"], out["pred_y"], out["pred_yaw"] = xs, ys, yaws
    q_xy = table[["true_x", "true_y"]].to_numpy()
    out["error_m"] = np.linalg.norm(out[["pred_x", "pred_y"]].to_numpy() - q_xy, axis=1)
    out["yaw_error_deg"] = np.degrees(np.abs(wrap_angles(np.array(yaws) - queries["yaw"].to_numpy())))
    out["icp_fitness"] = fitness
    out["icp_accepted"] = accepted
    return out


def trajectory_tum(table: pd.DataFrame, query_poses: pd.DataFrame, db_poses: pd.DataFrame) -> str:
    """Estimated positions as a TUM trajectory, on the query drive's timestamps.

    Orientation: the mode's estimated yaw (the top-1 database frame's, turned by 180° about z
    when the match was a turned-round view, or refined); height: the top-1 frame's.
    """
    q = query_poses.set_index("frame").loc[table["query_frame"]]
    d = db_poses.set_index("frame").loc[table["top1_frame"]]
    yaw = table["pred_yaw"].to_numpy()
    quat = np.column_stack([np.zeros(len(yaw)), np.zeros(len(yaw)), np.sin(yaw / 2), np.cos(yaw / 2)])
    xyz = np.column_stack([table["pred_x"], table["pred_y"], d["z"].to_numpy()])
    return "# timestamp tx ty tz qx qy qz qw\n" + tum_lines(q["time_s"].to_numpy(), xyz, quat)


def localize_all(db: pd.DataFrame, db_raw: Path, db_images: Path, queries: pd.DataFrame, q_raw: Path,
                 q_images: Path, models_dir: Path, protocol: str, p: LocalizeParams, sensors: dict,
                 index_dir: Path | None = None, reuse_indexes: bool = False,
                 modes: tuple[str, ...] = tuple(MODES), neighbours: dict | None = None
                 ) -> dict[str, pd.DataFrame]:
    """The per-query table of each of ``modes`` for one database and one set of queries.

    With ``index_dir`` each mode's database index (for the ICP modes: the map scans as ICP
    targets, ``<protocol>_icp_targets.npz``) is saved there as ``<protocol>_<mode>.npz`` (or,
    with ``reuse_indexes``, read from there: the robustness variants search the same map as
    the ``localize`` stage did). An ICP mode refines another mode's answers, so it needs
    that mode too. With ``neighbours`` (a dict) each of :data:`DISTANCE_MODES` asked for
    leaves there its (views, distances) of every query (:func:`neighbour_views`).
    ``p.low_memory`` returns the process's freed memory to the system from here on.
    """
    if p.low_memory:
        return_freed_memory()
    for name in modes:
        needed = MODES[name].refines
        if needed is not None and needed not in modes:
            raise ValueError(f"mode {name} refines mode {needed}'s answers: ask for both")
    sensor_height = lidar_height_m(sensors)
    tables: dict[str, pd.DataFrame] = {}
    built: dict = {}  # the last database index built, for the next mode with the same one
    for name, mode in MODES.items():
        if name not in modes:
            continue
        index_file = index_dir / f"{protocol}_{name}.npz" if index_dir is not None else None
        near = None
        if mode.kind == "scancontext":
            tables[name], near = localize_scancontext(
                db, db_raw, queries, q_raw, sensor_height,
                ScanContextSpec(max_radius_m=sensors["lidar"]["max_range_m"]), index_file, reuse_indexes)
        elif mode.kind == "icp":
            targets = index_dir / f"{protocol}_{ICP_TARGETS}.npz" if index_dir is not None else None
            # One mode makes the targets file, the next ones read it.
            reuse = reuse_indexes or (targets is not None and targets.is_file())
            tables[name] = refine_with_icp(tables[mode.refines], db, db_raw, queries, q_raw,
                                           icp_spec(mode.cloud), targets, reuse, mode.cloud, sensors,
                                           p.icp_threads)
        else:
            model_file = model_path(models_dir, protocol, mode.source) if mode.source else None
            if model_file is not None and not model_file.is_file():
                raise InputError(f"{model_file}: missing (run the train stage first)")
            tables[name], near = localize_mode(mode, db, db_images, queries, q_images, model_file, p,
                                               index_file, reuse_indexes, built)
        if neighbours is not None and name in DISTANCE_MODES and near is not None:
            neighbours[name] = near
    return tables


def write_neighbours(path: Path, query_frames: np.ndarray, map_frames: np.ndarray,
                     near: tuple[np.ndarray, np.ndarray]) -> None:
    """A mode's nearest views per query (``streetloc.track`` reads them): ``views`` (q, K,
    map row + n_map · turned, -1 padded), ``distances`` (q, K), and the frames they index."""
    atomic_write_npz(path, query_frames=np.asarray(query_frames, np.int64),
                     map_frames=np.asarray(map_frames, np.int64), views=near[0].astype(np.int64),
                     distances=near[1].astype(np.float32))


def run_localize_stage(p: LocalizeParams, tp: TrainParams, raw_dir: Path, images_dir: Path,
                       models_dir: Path, queries_dir: Path, index_dir: Path, neighbours_dir: Path) -> None:
    """Per-query tables of every mode and protocol; the ``drives`` protocol's map indexes
    under ``index_dir`` (read again by the robustness stages) and its modes' nearest views
    under ``neighbours_dir`` (read by the track stage)."""
    set_deterministic(tp.seed, tp.threads)
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    for drive in ("map", "query"):
        path = raw_dir / drive / "poses.csv"
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
    if not (raw_dir / "map" / "sensors.json").is_file():
        raise InputError(f"{raw_dir / 'map' / 'sensors.json'}: missing (run the simulate stage first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    with atomic_dir(queries_dir) as tmp_q, atomic_dir(index_dir) as tmp_i, \
            atomic_dir(neighbours_dir) as tmp_n:
        for protocol in PROTOCOLS:
            db, db_drive, queries, q_drive = protocol_frames(protocol, map_index, query_index,
                                                             tp.split_train_fraction, tp.split_seed)
            near: dict = {}
            tables = localize_all(db, raw_dir / db_drive, images_dir / db_drive, queries, raw_dir / q_drive,
                                  images_dir / q_drive, models_dir, protocol, p, sensors,
                                  tmp_i if protocol == "drives" else None,
                                  neighbours=near if protocol == "drives" else None)
            for name, table in tables.items():
                atomic_write_text(tmp_q / f"{protocol}_{name}.csv",
                                  table.to_csv(index=False, float_format="%.6f"))
                acc = (table["pred_street"] == table["true_street"]).mean()
                log.info("%s / %s: %d queries, street accuracy %.3f, mean error %.2f m", protocol, name,
                         len(table), acc, table["error_m"].mean())
            for name, arrays in near.items():
                write_neighbours(tmp_n / f"{protocol}_{name}.npz", queries["frame"].to_numpy(),
                                 db["frame"].to_numpy(), arrays)
