"""The per-query table every localization mode writes (single frame and tracked alike)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from streetloc.icp.query_icp import wrap_angles


def result_table(queries: pd.DataFrame, classes: np.ndarray, *, pred_street: np.ndarray, pred_xy: np.ndarray,
                 pred_yaw: np.ndarray, shares: np.ndarray, top_frame: np.ndarray, top_turned: np.ndarray,
                 top_xy: np.ndarray, neighbour_frames: list[str], neighbour_dists: list[str]) -> pd.DataFrame:
    """The per-query table every mode writes: per query, the predicted street, position and yaw,
    each street's vote share (columns of ``classes``), the top-1 map frame (turned round or not)
    and the K neighbours' frames and feature distances."""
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
