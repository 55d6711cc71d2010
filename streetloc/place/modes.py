"""The localization modes: what each matches (database images → query images), with which CNN,
and which recording of the query drive it reads."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from streetloc.core.io import InputError
from streetloc.imaging.kinds import kind_sensor


@dataclass(frozen=True)
class Mode:
    kind: str  # "cnn" | "retrieval" | "oracle" | "pixels" | "scancontext" | "icp"
    source: str | None = None  # the CNN's (or the retrieval descriptor's) training images
    database: str | None = None
    database_back: str | None = None  # the database view facing the other way ("rot180": turn the image)
    query: str | None = None
    thinned: str | None = None  # fog-thinned database views (with localize.thinned_views)
    refines: str | None = None  # icp: the mode whose answers it refines
    cloud: str | None = None  # icp: the query's point cloud, "lidar" (scan) or "depth" (camera)
    rerank: int = 0  # icp: the refined mode's first distinct candidates re-ranked by ICP (0: the top-1 only)
    also: str | None = None  # icp re-ranking: another mode whose first candidates join the refined's
    # icp re-ranking: a registration is accepted when it moves the candidate by at most this
    # (None: the cloud's IcpSpec check, as the top-1 ICP modes).
    max_correction_m: float | None = None
    turned_views: bool = False  # database also holds the wedges turned by the images' yaw offsets


RERANK_MAX_CORRECTION_M = 5.0  # the LiDAR re-ranking modes' acceptance: Recall@1's radius

MODES: dict[str, Mode] = {
    "paper": Mode("cnn", "lidar25d", "lidar25d", None, "fusion"),
    "lidar": Mode("cnn", "lidar25d", "lidar25d", "rot180", "lidar25d", "lidar25d_thinned"),
    "rgbd": Mode("cnn", "fusion", "fusion", None, "fusion"),
    "depth25d": Mode("cnn", "lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d",
                     turned_views=True),
    "depth25d_dense": Mode("cnn", "lidar25d_fov", "lidar25d_fov", "lidar25d_fov_back", "depth25d_dense",
                           turned_views=True),
    "oracle": Mode("oracle"),
    # The place descriptor trained for retrieval (streetloc/cnn/retrieval.py) on the map's LiDAR
    # 2.5D views, LiDAR 2.5D → LiDAR 2.5D as `lidar`; and its ICP refinement.
    "lidar_retrieval": Mode("retrieval", "lidar25d", "lidar25d", "rot180", "lidar25d", "lidar25d_thinned"),
    "lidar_retrieval_icp": Mode("icp", refines="lidar_retrieval", cloud="lidar"),
    # Its first candidates re-ranked by ICP fitness (streetloc/place/rerank.py). A candidate is a
    # place, not a pose estimate: a right one lies up to Recall@1's 5 m from the query, so its
    # registration may move it that far (the top-1 ICP modes' 2 m check guards the estimate
    # tracking follows).
    "lidar_retrieval_rerank": Mode("icp", refines="lidar_retrieval", cloud="lidar", rerank=5,
                                   max_correction_m=RERANK_MAX_CORRECTION_M),
    # ... with the Table I features' first 5 candidates (`lidar`) pooled with them: the two
    # descriptors miss different places (docs/localization.md).
    "lidar_union_rerank": Mode("icp", refines="lidar_retrieval", cloud="lidar", rerank=5, also="lidar",
                               max_correction_m=RERANK_MAX_CORRECTION_M),
    # Baselines: raw pixels (no CNN), Scan Context on the scans, and ICP refinement of `lidar`.
    "pixels": Mode("pixels", None, "lidar25d", "rot180", "lidar25d"),
    "scancontext": Mode("scancontext"),
    "lidar_icp": Mode("icp", refines="lidar", cloud="lidar"),
    # The camera's depth cloud registered against the matched map scan: camera-only ICP.
    "depth25d_icp": Mode("icp", refines="depth25d", cloud="depth"),
    # ... and the camera-only mode's first candidates re-ranked by the depth cloud's ICP fitness.
    "depth25d_rerank": Mode("icp", refines="depth25d", cloud="depth", rerank=5),
}
# The re-ranking modes register each query N times: one frame at a time only. Neither tracked
# (the tracked ICP modes register at the filter's estimate already) nor swept by the
# robustness variants (N registrations of every query in each of them).
RERANK_MODES = tuple(n for n, m in MODES.items() if m.rerank)
# The modes each robustness variant answers (run again on its drive, or the clear drive's).
SWEPT_MODES = tuple(n for n in MODES if n not in RERANK_MODES)
# The modes whose K nearest views the ``track`` stage filters over a drive.
DISTANCE_MODES = ("paper", "lidar", "rgbd", "depth25d", "scancontext", "pixels", "lidar_retrieval")
# ... and the ICP modes that refine their tracked estimates.
TRACKED_MODES = DISTANCE_MODES + tuple(n for n, m in MODES.items() if m.kind == "icp" and not m.rerank)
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


def mode_sensors(name: str) -> set[str]:
    """The sensors a mode reads of the database and the query drives (none for the oracle)."""
    mode = MODES[name]
    if mode.kind == "icp":
        return {s for base in base_modes(name) for s in mode_sensors(base)} | {query_sensor(name)}
    kinds = (mode.source, mode.database, mode.query, mode.thinned)
    return {kind_sensor(k) for k in kinds if k is not None} | (
        {"lidar"} if mode.kind == "scancontext" else set())


def base_modes(name: str) -> tuple[str, ...]:
    """The modes whose answers a mode builds on: an ICP mode's refined mode (and the mode
    pooled with it, ``also``); none for the others."""
    mode = MODES[name]
    return tuple(m for m in (mode.refines, mode.also) if m is not None)


def modes_for_sensors(sensors: tuple[str, ...]) -> tuple[str, ...]:
    """The modes (in :data:`MODES` order) that drives recorded with ``sensors`` can run: all of
    them with a LiDAR and a camera, the LiDAR ones (and the oracle) with a LiDAR alone."""
    return tuple(name for name in MODES if mode_sensors(name) <= set(sensors))


def read_mode_listing(path: Path, stage: str) -> list[str]:
    """The JSON list of modes a stage writes beside its per-mode files, in the order it ran
    them (an InputError naming the file when it is missing, not JSON or not such a list)."""
    try:
        names = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: missing (run the {stage} stage first)") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc.msg})") from None
    if not isinstance(names, list) or not all(isinstance(n, str) and n in MODES for n in names):
        raise InputError(f"{path}: expected a list of mode names among {', '.join(MODES)}")
    return names
