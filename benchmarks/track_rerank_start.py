"""The camera's tracked ICP mode with re-ranked candidates where it registers at the filter's
match (prints JSON; not a test).

``depth25d_icp`` tracked registers a frame at the filter's match wherever it follows nothing
(a segment's first frames, after a lost track: ``streetloc.tracking.icp_follow``). This
compares, on one city's outputs (``scale/cities/<city>/`` after ``dvc checkout``, or ``.``):

* ``pipeline``: the tracked table the ``track`` stage wrote (``reports/tracked/depth25d_icp.csv``);
* ``rerank_candidate``: the same, but wherever the match is registered, the frame's
  ``depth25d_rerank`` answer (``reports/queries/drives_depth25d_rerank.csv``: the best accepted
  fit among ``depth25d``'s first five places) replaces it when accepted and fitting better by
  more than ``--margin``.

Prints per rule the MED, the median error and the first fix (``evaluate``'s), the frames more
than 5 m off and the share within 5 m of the registered poses:

    python benchmarks/track_rerank_start.py --city scale/cities/streets10 [--margin 0] [--out FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import streetloc.tracking.drive_tracking as drive_tracking  # noqa: E402
from streetloc.config.params import load_params  # noqa: E402
from streetloc.core.protocols import DriveFrames  # noqa: E402
from streetloc.evaluation.tables import table_metrics  # noqa: E402
from streetloc.imaging.image_files import read_index  # noqa: E402
from streetloc.place.modes import ICP_TARGETS  # noqa: E402
from streetloc.tracking.bayes_filter import TrackSpec  # noqa: E402
from streetloc.tracking.icp_follow import follow_drive  # noqa: E402


def pose_errors(table: pd.DataFrame) -> dict[str, float]:
    """The evaluate stage's MED, median and first fix of a tracked table, and how many of its
    registered poses lie more than 5 m off (its ``recall1_5m`` is the filter's view's)."""
    metrics = table_metrics(table)
    e = table["error_m"].to_numpy()
    return {**{k: metrics[k] for k in ("med_m", "median_m", "first_fix_m")},
            "frames_over_5m": int((e > 5).sum()), "within_5m": round(float((e <= 5).mean()), 6)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--city", type=Path, default=Path("."), help="a city's directory (params.yaml, data/)")
    ap.add_argument("--margin", type=float, default=0.0, help="fitness the re-ranked answer must win by")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = ap.parse_args()
    city = args.city
    p = load_params(city / "params.yaml")
    # One thread: one follow_drive call over the whole drive, so frame t of the call is row t.
    spec = dataclasses.replace(TrackSpec(**p.track.model_dump()), icp_threads=1)
    raw, images = city / "data" / "raw", city / "data" / "images"
    db, queries = read_index(images, "map"), read_index(images, "query")
    poses = pd.read_csv(raw / "query" / "poses.csv")
    odometry = drive_tracking.query_odometry(poses, queries["frame"].to_numpy())
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    targets = city / "data" / "features" / f"drives_{ICP_TARGETS}.npz"
    own = pd.read_csv(city / "reports" / "tracked" / "depth25d.csv")
    rerank = pd.read_csv(city / "reports" / "queries" / "drives_depth25d_rerank.csv")
    assert np.array_equal(rerank["query_frame"].to_numpy(), own["query_frame"].to_numpy())
    rr_pose = rerank[["pred_x", "pred_y", "pred_yaw"]].to_numpy(dtype=float)
    rr_fit, rr_kept = rerank["icp_fitness"].to_numpy(), rerank["icp_accepted"].to_numpy().astype(bool)

    def with_rerank(segments, odom, own_pose, register_at, register_match, follow_spec):
        assert len(own_pose) == len(rerank)

        def better_match(t: int):
            match = register_match(t)
            if rr_kept[t] and (match is None or not match[2] or rr_fit[t] > match[1] + args.margin):
                return rr_pose[t].copy(), float(rr_fit[t]), True
            return match
        return follow_drive(segments, odom, own_pose, register_at, better_match, follow_spec)

    # The pipeline's rule: the track stage's own table, not registered again.
    out = {"city": str(city), "queries": len(queries), "margin": args.margin,
           "pipeline": pose_errors(pd.read_csv(city / "reports" / "tracked" / "depth25d_icp.csv"))}
    drive_tracking.follow_drive = with_rerank
    try:
        table = drive_tracking.tracked_icp_table(own, DriveFrames(db, raw / "map"),
                                                 DriveFrames(queries, raw / "query"), odometry, "depth",
                                                 sensors, targets, True, spec)
    finally:
        drive_tracking.follow_drive = follow_drive
    out["rerank_candidate"] = pose_errors(table)
    print(json.dumps(out, indent=1))
    if args.out:
        args.out.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
