"""Re-ranking a mode's nearest views by ICP, over the number of candidates re-ranked (prints
JSON; not a test). The re-ranking modes are points of it (5 candidates: ``streetloc.place.modes``):
``depth25d_rerank`` is ``--mode depth25d --cloud depth``, ``lidar_retrieval_rerank`` is ``--mode
lidar_retrieval --max-correction-m 5`` and ``lidar_union_rerank`` the same with ``--also lidar``.

On one city's outputs of the city-size study (``scale/cities/<city>/``, after ``dvc checkout``)
or of the pipeline (``.``): the ``drives`` protocol's K-NN candidates of a mode
(``data/matches/drives_<mode>.npz``), and the map and query scans. Each query's scan is
registered by the pipeline's point-to-plane ICP (``streetloc.icp.query_icp.register_at_matches``:
the query's LiDAR scan with ``lidar_icp``'s settings, or with ``--cloud depth`` its camera's depth
cloud with ``depth25d_icp``'s) against each of its first N distinct candidate map frames, and the
candidate whose registration is accepted with the highest fitness is kept (none accepted: the
first candidate, as the mode itself answers). Printed per N: Recall@1 within 5 and 10 m of that
candidate's map frame (the retrieval figure, as ``reports/metrics.json``'s), the mean error of
the registered pose, and the share of queries whose true place (a candidate within 5 m) is among
the first N (the most re-ranking can find):

    python benchmarks/icp_rerank.py --city scale/cities/streets10 --mode lidar_retrieval --depths 1,3,5,10
    python benchmarks/icp_rerank.py --city scale/cities/streets10 --mode depth25d --cloud depth
    python benchmarks/icp_rerank.py --mode lidar_retrieval --also lidar --depths 5 --max-correction-m 5
    python benchmarks/icp_rerank.py --mode lidar_retrieval --also lidar --depths 5 --max-correction-m 5 \
        --also-margins 0,0.01,0.02,0.03
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from streetloc.config.params import load_params
from streetloc.core.io import read_npz
from streetloc.core.protocols import DriveFrames, protocol_frames
from streetloc.icp.query_icp import register_at_matches
from streetloc.icp.registration import icp_spec
from streetloc.imaging.image_files import read_index
from streetloc.place.rerank import candidate_views, pooled_candidates


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--city", type=Path, default=Path("."), help="a city's directory (params.yaml, data/)")
    ap.add_argument("--mode", default="lidar_retrieval")
    ap.add_argument("--cloud", choices=("lidar", "depth"), default="lidar", help="the query cloud registered")
    ap.add_argument("--depths", default="1,3,5,10", help="candidates re-ranked, comma-separated")
    ap.add_argument("--also", default=None,
                    help="a second mode whose first N candidates join the first mode's (lidar_union_rerank)")
    ap.add_argument("--also-margins", default=None,
                    help="with --also, comma-separated fitness margins: the other mode's best fit wins "
                         "only where it beats the first mode's best by more (prints Recall@1 5 m for each)")
    ap.add_argument("--max-correction-m", type=float, default=None,
                    help="accept registrations moving the candidate this far (default: the cloud's "
                         "IcpSpec's, 2 m; the LiDAR re-ranking modes: 5)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = ap.parse_args()
    depths = sorted(int(d) for d in args.depths.split(","))
    p = load_params(args.city / "params.yaml")
    raw, images = args.city / "data" / "raw", args.city / "data" / "images"
    map_index, query_index = read_index(images, "map"), read_index(images, "query")
    db, db_drive, queries, q_drive = protocol_frames("drives", map_index, query_index,
                                                     p.train.split_train_fraction, p.train.split_seed)
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    matches = read_npz(args.city / "data" / "matches" / f"drives_{args.mode}.npz", f"{args.mode} matches")
    # Each query's candidate views: the mode's first N, then (--also) the other mode's first N.
    cand = candidate_views(matches, depths[-1])
    if args.also:
        other = read_npz(args.city / "data" / "matches" / f"drives_{args.also}.npz", f"{args.also} matches")
        cand = pooled_candidates(cand, candidate_views(other, depths[-1]))
    cand_f, cand_t = cand["frame"], cand["turned"]
    q_frames = matches["query_frame"]
    q_xy = np.column_stack([matches["query_x"], matches["query_y"]])
    map_xy = db.set_index("frame").loc[:, ["x", "y"]]
    cand_xy = map_xy.loc[cand_f.ravel()].to_numpy().reshape(*cand_f.shape, 2)
    cand_err = np.linalg.norm(cand_xy - q_xy[:, None, :], axis=2)  # (q, depth): each candidate's distance
    database, query = DriveFrames(db, raw / db_drive), DriveFrames(queries, raw / q_drive)
    spec = icp_spec(args.cloud)
    if args.max_correction_m is not None:
        spec = dataclasses.replace(spec, max_correction_m=args.max_correction_m)
    fitness = np.full(cand_f.shape, -1.0)
    pose_xy = np.full((*cand_f.shape, 2), np.nan)
    t0 = time.perf_counter()
    registrations = 0
    for j in range(cand_f.shape[1]):
        new = cand["new"][:, j]  # a view listed earlier is registered once
        reg = register_at_matches(q_frames[new], cand_f[new, j], cand_t[new, j], database, query,
                                  spec, cloud=args.cloud, sensors=sensors,
                                  threads=args.threads)
        registrations += int(new.sum())
        accepted = reg["accepted"].astype(bool)
        fitness[np.flatnonzero(new)[accepted], j] = reg["fitness"][accepted]
        pose_xy[np.flatnonzero(new)[accepted], j] = np.column_stack([reg["x"], reg["y"]])[accepted]
    icp_s = time.perf_counter() - t0
    # A view listed twice has the registration of its first listing (the same pair, the same ICP).
    key = cand_f.astype(np.int64) * 2 + cand_t.astype(np.int64)
    for j in range(1, key.shape[1]):
        again = np.flatnonzero(~cand["new"][:, j])
        first = np.argmax(key[again, :j] == key[again, j:j + 1], axis=1)
        fitness[again, j], pose_xy[again, j] = fitness[again, first], pose_xy[again, first]
    out = {"city": str(args.city), "mode": args.mode, "cloud": args.cloud, "queries": int(len(q_frames)),
           "also": args.also, "max_correction_m": spec.max_correction_m,
           "icp_seconds_per_registration": round(icp_s / max(registrations, 1), 4),
           "depths": {}}
    rows = np.arange(len(q_frames))
    for n in depths:
        # The columns of depth n: the mode's first n, then (with --also) the other's first n.
        cols = np.r_[np.arange(n), depths[-1] + np.arange(n)] if args.also else np.arange(n)
        best = cols[np.argmax(fitness[:, cols], axis=1)]  # the first of equal maxima: the better ranked
        best = np.where(fitness[rows, best] < 0, 0, best)  # none accepted: the mode's own top-1
        err = cand_err[rows, best]
        reg_err = np.linalg.norm(pose_xy[rows, best] - q_xy, axis=1)
        found = (cand_err[:, cols] <= 5.0).any(axis=1)
        out["depths"][n] = {"recall1_5m": round(float(np.mean(err <= 5.0)), 6),
                            "recall1_10m": round(float(np.mean(err <= 10.0)), 6),
                            "registered_share": round(float(np.mean(np.isfinite(reg_err))), 6),
                            "registered_med_m": round(float(np.nanmean(reg_err)), 4),
                            "registrations_per_query": round(float(_distinct_per_row(key[:, cols]).mean()),
                                                             3),
                            "true_place_among_first_n": round(float(np.mean(found)), 6)}
        if args.also and args.also_margins:
            first, other = np.arange(n), depths[-1] + np.arange(n)
            kept = {m: _margin_choice(fitness, first, other, float(m)) for m in args.also_margins.split(",")}
            out["depths"][n]["recall1_5m_by_also_margin"] = {
                m: round(float(np.mean(cand_err[rows, best] <= 5.0)), 6) for m, best in kept.items()}
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


def _margin_choice(fitness: np.ndarray, first: np.ndarray, other: np.ndarray, margin: float) -> np.ndarray:
    """Per query, the column kept when the other mode's best accepted fit (columns ``other``)
    must beat the first mode's best (``first``) by more than ``margin``; none accepted: 0."""
    rows = np.arange(len(fitness))
    own, alt = first[np.argmax(fitness[:, first], axis=1)], other[np.argmax(fitness[:, other], axis=1)]
    own_fit = np.where(fitness[rows, own] < 0, -np.inf, fitness[rows, own])
    best = np.where(fitness[rows, alt] > own_fit + margin, alt, own)
    return np.where(fitness[rows, best] < 0, 0, best)


def _distinct_per_row(key: np.ndarray) -> np.ndarray:
    ordered = np.sort(key, axis=1)
    return 1 + (np.diff(ordered, axis=1) != 0).sum(axis=1)


if __name__ == "__main__":
    main()
