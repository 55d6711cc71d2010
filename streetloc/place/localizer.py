"""Localizing a set of queries against a database: every mode → per-query tables.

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

import dataclasses
import math
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import pandas as pd

from streetloc.cnn.network import (
    extract_features,
    inference_network,
    load_model,
    return_freed_memory,
)
from streetloc.cnn.retrieval import embed_descriptors, load_descriptor
from streetloc.cnn.training import model_path, retrieval_model_path
from streetloc.config.params import LocalizeParams
from streetloc.core.io import (
    InputError,
    atomic_write_npz,
    read_npz,
    read_pcd,
    tum_lines,
)
from streetloc.core.protocols import DriveFrames
from streetloc.icp.query_icp import QueryClouds, register_at_matches, wrap_angles
from streetloc.icp.registration import IcpSpec, icp_spec
from streetloc.imaging.image_files import load_images
from streetloc.imaging.kinds import split_turned_view
from streetloc.place.knn import (
    FeatureIndex,
    IndexSpec,
    build_index,
    load_index,
    query_index,
    save_index,
)
from streetloc.place.matches import icp_matches, knn_matches, table_matches, top_matches, vote_all, vote_table
from streetloc.place.modes import DISTANCE_MODES, ICP_TARGETS, MODES, PIXELS_SIZE, Mode, base_modes
from streetloc.place.rerank import Register, candidate_views, memoized, pooled_candidates, rerank_by_icp
from streetloc.place.result_tables import result_table
from streetloc.place.scancontext import ScanContextIndex, ScanContextSpec, scan_context
from streetloc.sensor_models.beams import lidar_height_m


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
# (streetloc.cnn.network.SparseInputNetwork).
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
    retrieval = mode.kind == "retrieval"  # a retrieval descriptor, else a Table I CNN's features
    model = load_descriptor(model_file)[0] if retrieval else load_model(model_file)[0]
    nets: dict[bool, object] = {}

    def embed(imgs: np.ndarray, kind: str) -> np.ndarray:
        sparse = is_sparse_kind(kind)
        if sparse not in nets:
            nets[sparse] = inference_network(model, sparse_input=sparse)
        if retrieval:
            return embed_descriptors(model, imgs, p.batch_size, nets[sparse], sparse_input=sparse)
        return extract_features(model, imgs, p.feature_layer, p.batch_size, nets[sparse], sparse_input=sparse)
    return embed


def search_depth(p: LocalizeParams) -> int:
    """Nearest database rows searched per query: the vote's ``candidates`` (it reads the first
    ``k``) and the track stage's ``track_neighbours``. The first columns of a deeper search are
    the same rows and distances (ties go to the lower row either way), so neither ``k`` nor the
    depth changes what a shallower search found."""
    return max(p.candidates, p.track_neighbours)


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
        return build_index(db[["x", "y"]].to_numpy(), search_depth(p), 0)  # exact: it is the floor
    blocks = database_blocks(mode, p, db.columns)
    feats = None
    for b, (kind, turned, _) in enumerate(blocks):
        flip = turned and mode.database_back == "rot180"  # the 360° scan seen from the other heading
        block = embed_images(embed, db_images, db, kind, p.batch_size, flip)
        if feats is None:
            feats = np.empty((len(blocks) * len(db), block.shape[1]), np.float32)
        feats[b * len(db):(b + 1) * len(db)] = block
    # A retrieval descriptor is compact and unit-length as trained: not projected.
    pca_dims = 0 if mode.kind == "retrieval" else p.pca_dims
    return build_index(feats, search_depth(p), pca_dims, spec=index_spec(p))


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


def neighbour_views(dist: np.ndarray, idx: np.ndarray, n_frames: int, turned_blocks: list[bool]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Database rows → the track filter's views (``streetloc.tracking.bayes_filter.MapViews``: map row ``i``,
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


def match_mode(mode: Mode, db: pd.DataFrame, db_images: Path, queries: pd.DataFrame, q_images: Path,
               model_file: Path | None, p: LocalizeParams, index_file: Path | None = None,
               reuse_index: bool = False, built: dict | None = None
               ) -> tuple[dict[str, np.ndarray], tuple[np.ndarray, np.ndarray] | None]:
    """A retrieval mode (CNN, pixels or oracle) under one protocol → its matches (each query's
    :func:`search_depth` nearest database rows: :func:`knn_matches`), and (CNN and pixels) each
    query's ``localize.track_neighbours`` nearest views and distances (:func:`neighbour_views`).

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
    q_feats = (queries[["x", "y"]].to_numpy() if mode.kind == "oracle"
               else embed_images(embed, q_images, queries, mode.query, p.batch_size))
    dist_all, idx_all = query_index(index, q_feats)
    # The track filter's views: the track_neighbours nearest, whatever the vote's k.
    n_near = p.track_neighbours
    near = (None if mode.kind == "oracle"
            else neighbour_views(dist_all[:, :n_near], idx_all[:, :n_near], len(db), turned_blocks))
    db_xy, db_yaw, db_street, db_frame, turned = _turned_database(db, blocks)
    rows = {"x": db_xy[:, 0], "y": db_xy[:, 1], "yaw": db_yaw, "street": db_street, "frame": db_frame,
            "turned": turned}
    return knn_matches(queries, dist_all, idx_all, rows, np.unique(db["street"].to_numpy())), near


def localize_mode(mode: Mode, db: pd.DataFrame, db_images: Path, queries: pd.DataFrame, q_images: Path,
                  model_file: Path | None, p: LocalizeParams, index_file: Path | None = None,
                  reuse_index: bool = False, built: dict | None = None
                  ) -> tuple[pd.DataFrame, tuple[np.ndarray, np.ndarray] | None]:
    """:func:`match_mode`, then the vote with ``localize.k``: the per-query table and the
    track filter's views."""
    matches, near = match_mode(mode, db, db_images, queries, q_images, model_file, p, index_file,
                               reuse_index, built)
    return vote_table(matches, p.k), near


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
    table = result_table(queries, classes, pred_street=pred_street, pred_xy=db_xy[top], pred_yaw=pred_yaw,
                         shares=shares, top_frame=frames, top_turned=np.abs(top_yaw) > math.pi / 2,
                         top_xy=db_xy[top], neighbour_frames=[str(f) for f in frames],
                         neighbour_dists=[f"{d:.4f}" for d in top_dist])
    k = max(len(r[0]) for r in ranked) if ranked else 0
    views = np.full((len(ranked), k), -1, np.int64)
    dists = np.full((len(ranked), k), np.inf, np.float32)
    for q, (cand, dist, yaw) in enumerate(ranked):
        views[q, :len(cand)] = np.where(np.abs(yaw) > math.pi / 2, len(db), 0) + cand
        dists[q, :len(cand)] = dist
    return table, (views, dists)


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


def mode_model_path(models_dir: Path, protocol: str, mode: Mode) -> Path | None:
    """The model file a mode embeds with (None: a mode without one)."""
    if mode.source is None:
        return None
    if mode.kind == "retrieval":
        return retrieval_model_path(models_dir, protocol, mode.source)
    return model_path(models_dir, protocol, mode.source)


def rerank_icp_spec(mode: Mode) -> IcpSpec:
    """The registration settings of a re-ranking ``mode``: its cloud's, accepting moves up to
    the mode's ``max_correction_m`` where it sets one."""
    spec = icp_spec(mode.cloud)
    if mode.max_correction_m is None:
        return spec
    return dataclasses.replace(spec, max_correction_m=mode.max_correction_m)


def _registrar(database: DriveFrames, query: DriveFrames, cloud: str, spec: IcpSpec, targets: Path | None,
               reuse: bool, sensors: dict, threads: int, clouds: QueryClouds) -> Register:
    """:func:`register_at_matches` of one query drive's ``cloud`` against the map with ``spec``,
    the map's targets read from ``targets`` once a mode has saved them there (or with
    ``reuse``); each pair registered once (:func:`memoized`)."""
    def register(query_frames: np.ndarray, map_frames: np.ndarray, turned: np.ndarray
                 ) -> dict[str, np.ndarray]:
        reuse_now = reuse or (targets is not None and targets.is_file())
        return register_at_matches(query_frames, map_frames, turned, database, query, spec,
                                   targets, reuse_now, cloud, sensors, threads, clouds)
    return memoized(register)


def _top1_registrations(matches: dict[str, dict[str, np.ndarray]], mode: Mode
                        ) -> dict[str, np.ndarray] | None:
    """The registrations at the top-1 matches of the mode a re-ranking ``mode`` refines, where
    an ICP mode refining it with the same cloud and checks has made them already (None: not
    made)."""
    if rerank_icp_spec(mode) != icp_spec(mode.cloud):
        return None
    for name, other in MODES.items():
        if (name in matches and other.kind == "icp" and not other.rerank and other.refines == mode.refines
                and other.cloud == mode.cloud):
            return {key.removeprefix("registered_"): v for key, v in matches[name].items()
                    if key.startswith("registered_")}
    return None


def match_all(database: DriveFrames, query: DriveFrames, models_dir: Path, protocol: str,
              p: LocalizeParams, sensors: dict, index_dir: Path | None = None, reuse_indexes: bool = False,
              modes: tuple[str, ...] = tuple(MODES), neighbours: dict | None = None,
              clouds: QueryClouds | None = None) -> dict[str, dict[str, np.ndarray]]:
    """The matches of each of ``modes`` (in :data:`MODES` order) for one database and one set of
    queries: everything of a mode's answer that the vote's K does not change (the nearest rows
    searched, Scan Context's tables, the ICP registrations at the top-1 matches or, for a
    re-ranking mode, at the best of the first candidates: :mod:`streetloc.place.rerank`).
    :func:`vote_all` turns them into per-query tables.

    With ``index_dir`` each mode's database index (for the ICP modes: the map scans as ICP
    targets, ``<protocol>_icp_targets.npz``) is saved there as ``<protocol>_<mode>.npz`` (or,
    with ``reuse_indexes``, read from there: the robustness variants search the same map as
    the ``localize`` stage did). An ICP mode refines another mode's answers, so it needs
    that mode too. With ``neighbours`` (a dict) each of :data:`DISTANCE_MODES` asked for
    leaves there its (views, distances) of every query (:func:`neighbour_views`).
    ``p.low_memory`` returns the process's freed memory to the system from here on.
    ``clouds``: the query drive's ICP sources, shared by the ICP modes (and, where the caller
    passes its own, by the tracked ones after them).
    """
    clouds = clouds if clouds is not None else QueryClouds()
    if p.low_memory:
        return_freed_memory()
    for name in modes:
        for needed in base_modes(name):
            if needed not in modes:
                raise ValueError(f"mode {name} builds on mode {needed}'s answers: ask for both")
            if MODES[name].rerank and MODES[needed].kind in ("scancontext", "icp"):
                raise ValueError(f"mode {name} re-ranks nearest views, which mode {needed} does not have")
    db, queries = database.rows, query.rows
    sensor_height = lidar_height_m(sensors)
    matches: dict[str, dict[str, np.ndarray]] = {}
    built: dict = {}  # the last database index built, for the next mode with the same one
    registrars: dict[tuple[str, IcpSpec], Register] = {}  # the re-ranking modes', by cloud and checks
    for name, mode in MODES.items():
        if name not in modes:
            continue
        index_file = index_dir / f"{protocol}_{name}.npz" if index_dir is not None else None
        near = None
        if mode.kind == "scancontext":
            table, near = localize_scancontext(
                db, database.raw, queries, query.raw, sensor_height,
                ScanContextSpec(max_radius_m=sensors["lidar"]["max_range_m"]), index_file, reuse_indexes)
            matches[name] = table_matches(table)
        elif mode.kind == "icp":
            targets = index_dir / f"{protocol}_{ICP_TARGETS}.npz" if index_dir is not None else None
            # One mode makes the targets file, the next ones read it.
            reuse = reuse_indexes or (targets is not None and targets.is_file())
            if mode.rerank:
                spec = rerank_icp_spec(mode)
                if (mode.cloud, spec) not in registrars:
                    registrars[mode.cloud, spec] = _registrar(database, query, mode.cloud, spec, targets,
                                                              reuse_indexes, sensors, p.icp_threads, clouds)
                register = registrars[mode.cloud, spec]
                candidates = candidate_views(matches[mode.refines], mode.rerank)
                if mode.also is not None:
                    also = candidate_views(matches[mode.also], mode.rerank)
                    candidates = pooled_candidates(candidates, also)
                registered = rerank_by_icp(candidates, matches[mode.refines]["query_frame"], register,
                                           _top1_registrations(matches, mode))
            else:
                query_frames, top_frames, top_turned = top_matches(matches[mode.refines])
                registered = register_at_matches(query_frames, top_frames, top_turned, database, query,
                                                 icp_spec(mode.cloud), targets, reuse, mode.cloud, sensors,
                                                 p.icp_threads, clouds)
            matches[name] = icp_matches(mode.refines, registered, queries)
        else:
            model_file = mode_model_path(models_dir, protocol, mode)
            if model_file is not None and not model_file.is_file():
                stage = "train_retrieval" if mode.kind == "retrieval" else "train"
                raise InputError(f"{model_file}: missing (run the {stage} stage first)")
            matches[name], near = match_mode(mode, db, database.images, queries, query.images, model_file, p,
                                             index_file, reuse_indexes, built)
        if neighbours is not None and name in DISTANCE_MODES and near is not None:
            neighbours[name] = near
    return matches


def localize_all(database: DriveFrames, query: DriveFrames, models_dir: Path, protocol: str,
                 p: LocalizeParams, sensors: dict, index_dir: Path | None = None, reuse_indexes: bool = False,
                 modes: tuple[str, ...] = tuple(MODES), neighbours: dict | None = None,
                 clouds: QueryClouds | None = None) -> dict[str, pd.DataFrame]:
    """The per-query table of each of ``modes``: :func:`match_all`, then :func:`vote_all` with
    ``localize.k``."""
    return vote_all(match_all(database, query, models_dir, protocol, p, sensors, index_dir, reuse_indexes,
                              modes, neighbours, clouds), p.k)


def write_neighbours(path: Path, query_frames: np.ndarray, map_frames: np.ndarray,
                     near: tuple[np.ndarray, np.ndarray]) -> None:
    """A mode's nearest views per query (``streetloc.tracking.bayes_filter`` reads them): ``views`` (q, K,
    map row + n_map · turned, -1 padded), ``distances`` (q, K), and the frames they index."""
    atomic_write_npz(path, query_frames=np.asarray(query_frames, np.int64),
                     map_frames=np.asarray(map_frames, np.int64), views=near[0].astype(np.int64),
                     distances=near[1].astype(np.float32))
