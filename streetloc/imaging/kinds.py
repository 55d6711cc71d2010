"""The image kinds the images stage writes, the sensor each is made from, and the names of
the turned camera-view wedges (``<kind>_yaw<δ>``)."""

from __future__ import annotations

import re

from streetloc.config.params import ImagesParams

KINDS = ("lidar25d", "lidar25d_thinned", "lidar25d_fov", "lidar25d_fov_back", "fusion", "depth25d",
         "depth25d_dense")
KIND_SENSOR = {"lidar25d": "lidar", "lidar25d_thinned": "lidar", "lidar25d_fov": "lidar",
               "lidar25d_fov_back": "lidar", "fusion": "camera", "depth25d": "camera",
               "depth25d_dense": "camera"}
DRIVES = ("map", "query")
FOV_KINDS = ("lidar25d_fov", "lidar25d_fov_back")  # the camera-view wedges, which also come turned
_TURNED_VIEW = re.compile(r"(\w+?)_yaw([+-]\d+(?:\.\d+)?(?:e[+-]\d+)?)")  # as format "+g" writes it
POSE_COLUMNS = ("frame", "time_s", "x", "y", "yaw", "street", "street_name", "s_m", "condition")


def turned_view_kind(kind: str, yaw_deg: float) -> str:
    """The image kind of the camera-view wedge ``kind`` with the camera turned by ``yaw_deg``
    (left positive), e.g. ``lidar25d_fov_yaw+2.5``."""
    if kind not in FOV_KINDS:
        raise ValueError(f"only the camera-view wedges {FOV_KINDS} come turned, not {kind!r}")
    return f"{kind}_yaw{yaw_deg:+g}"


def split_turned_view(kind: str) -> tuple[str, float]:
    """(the wedge's kind, the camera's yaw in degrees) of an image kind; 0 for an unturned one."""
    turned = _TURNED_VIEW.fullmatch(kind)
    if turned and turned[1] in FOV_KINDS:
        return turned[1], float(turned[2])
    return kind, 0.0


def kind_sensor(kind: str) -> str:
    """The sensor an image kind is made from: ``lidar`` or ``camera``."""
    return KIND_SENSOR[split_turned_view(kind)[0]]


def drive_kinds(drive: str, p: ImagesParams, sensors: tuple[str, ...] = ("lidar", "camera")
                ) -> tuple[str, ...]:
    """The image kinds the stage makes for a drive recorded with ``sensors``: every kind made
    from them, and on the map drive (the database) the turned wedges of
    ``images.fov_yaw_offsets_deg`` too. The camera-view wedges need the camera's view: without a
    camera there are none."""
    kinds = tuple(k for k in KINDS
                  if KIND_SENSOR[k] in sensors and (k not in FOV_KINDS or "camera" in sensors))
    if drive != "map" or "camera" not in sensors:
        return kinds
    return kinds + tuple(turned_view_kind(k, d) for k in FOV_KINDS for d in p.fov_yaw_offsets_deg)
