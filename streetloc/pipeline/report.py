"""The ``report`` stage's logic: ``reports/report.md``, like the paper's Tables II–III and more."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import yaml

from streetloc.core.io import InputError, atomic_write_text

# The paper's Table III, as reported (accuracy, mean error, amount of data).
PAPER_TABLE_III = [
    ("RGB + GPS + compass [26]", "Faster R-CNN & FFNN", "not mentioned", "28.47 m", "–", "1625 data"),
    ("RGB-D and CRF [27]", "ORB-SLAM2", "91.2 %", "4.41 m", "–", "500 3D object models"),
    ("Paper: RGB-D & LiDAR", "CNN + PCA + KNN", "98.15 %", "1.36 m", "0.25", "300 data"),
]
MODE_DATA = {"paper": "map LiDAR 2.5D → query IHS fusion", "lidar": "LiDAR 2.5D → LiDAR 2.5D",
             "rgbd": "IHS fusion → IHS fusion",
             "depth25d": "LiDAR 2.5D (camera view) → depth-2.5D sampled at the LiDAR's beams",
             "depth25d_dense": "LiDAR 2.5D (camera view) → depth-2.5D, all depth pixels",
             "depth25d_icp": "`depth25d` + point-to-plane ICP of the depth cloud (camera only)",
             "oracle": "true position → nearest map frame",
             "pixels": "LiDAR 2.5D pixels (56×56, no CNN) → same", "scancontext": "Scan Context on the scans",
             "lidar_icp": "`lidar` + point-to-plane ICP",
             "lidar_retrieval": "LiDAR 2.5D → LiDAR 2.5D, descriptor trained for retrieval",
             "lidar_retrieval_icp": "`lidar_retrieval` + point-to-plane ICP",
             "lidar_retrieval_rerank": "`lidar_retrieval`'s first 5 places re-ranked by ICP fitness",
             "lidar_union_rerank": "the first 5 places of `lidar_retrieval` and `lidar` re-ranked by ICP",
             "depth25d_rerank": "`depth25d`'s first 5 places re-ranked by the depth cloud's ICP fitness"}


ALGORITHMS = {"oracle": "—", "pixels": "K-NN on pixels",
              "scancontext": "Scan Context (ring key + column shift)",
              "lidar_icp": "CNN + K-NN + ICP (Open3D)", "depth25d_icp": "CNN + K-NN + ICP (Open3D)",
              "lidar_retrieval": "CNN (triplet loss, metres-mined) + K-NN",
              "lidar_retrieval_icp": "CNN (triplet loss) + K-NN + ICP (Open3D)",
              "lidar_retrieval_rerank": "CNN (triplet loss) + K-NN + ICP re-ranking (Open3D)",
              "lidar_union_rerank": "two CNNs + K-NN + ICP re-ranking (Open3D)",
              "depth25d_rerank": "CNN + K-NN + ICP re-ranking (Open3D)"}
TRACKED_ALGORITHM = " + Bayes filter on wheel odometry"


SCAN_CONTEXT_NOTE = (
    "The `scancontext` row is Scan Context as Kim & Kim publish it (IROS 2018 and their public code). "
    "Kept: 20 rings × 60 sectors; each bin the maximum point height, heights offset by the sensor's "
    "height above the ground so that empty bins are 0; the ring key as the authors' code computes it, "
    "the mean of each ring's bins (the paper's eq. 7 writes the occupancy ratio); 10 candidates from a "
    "k-d tree over ring keys; the distance 1 − the mean cosine similarity over the columns non-empty "
    "in both descriptors, minimised over every column shift (their Python code's exhaustive search). "
    "Adapted: the radius is our LiDAR's 30 m range (the published 80 m suits a 120 m HDL-64), and the "
    "C++ code's sector-key pre-alignment, which only saves time, is left out.")


def _md_table(df: pd.DataFrame, fmt: str = "{:.3f}") -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):  # per-column types: integer columns print as integers
        lines.append("| " + " | ".join(fmt.format(v) if isinstance(v, float) else str(v) for v in row) + " |")
    return "\n".join(lines)


PER_STREET_METRICS = (("street_accuracy", "Street accuracy", "{:.3f}"),
                      ("med_m", "Mean error (MED, m)", "{:.2f}"))


def per_street_tables(per_street: pd.DataFrame, protocol: str = "drives") -> list[str]:
    """One markdown table per metric in ``PER_STREET_METRICS``: a row per mode (in the order
    the evaluate stage wrote them) and a column per street headed by its number and name
    (``1 Cedar Avenue``), so that a reader compares the modes down a column and the streets
    along a row; each table under its metric's heading line."""
    rows = per_street[per_street["protocol"] == protocol]
    modes = list(dict.fromkeys(rows["mode"]))
    streets = rows[["street", "street_name"]].drop_duplicates().sort_values("street")
    headers = {s: f"{s} {n}" for s, n in zip(streets["street"], streets["street_name"])}
    out = []
    for metric, title, fmt in PER_STREET_METRICS:
        table = (rows.pivot(index="mode", columns="street", values=metric)
                 .reindex(index=modes, columns=list(headers)).rename(columns=headers))
        table.columns.name = None
        out += [f"{title}:", _md_table(table.rename_axis("mode").reset_index(), fmt)]
    return out


def _reading(m: dict) -> str:
    d = m["drives"]
    best = max((k for k in d if k != "oracle"), key=lambda k: (d[k]["street_accuracy"], -d[k]["med_m"]))
    o, b, p, r = d["oracle"], d[best], d["paper"], m["random70"]
    lines = [
        f"* Best mode on a separate second drive (`drives`): **{best}**, street accuracy "
        f"{b['street_accuracy']:.3f}, mean error (MED) {b['med_m']:.2f} m against the oracle's "
        f"{o['med_m']:.2f} m (the query line runs 1 m beside the map's and its frames fall half a spacing "
        f"between the map's, so no retrieval can average less), Recall@1 within 5 m {b['recall1_5m']:.3f}.",
        f"* The paper-faithful cross-modal mode (`paper`: a CNN trained on LiDAR 2.5D images, queried with "
        f"IHS fusion images) reaches street accuracy {p['street_accuracy']:.3f} and MED {p['med_m']:.1f} m: "
        f"a LiDAR top view and a camera image share no structure the features could match, so the "
        f"method as described cannot localize; the paper's 98.15 % comes from a within-modality 70/30 split.",
        f"* `random70` (the paper's protocol) gives {r[best]['street_accuracy']:.3f} accuracy and MED "
        f"{r[best]['med_m']:.2f} m for `{best}`: every test frame has its neighbours 0.5 m away in the "
        f"database, so this protocol measures interpolation between recorded frames, not relocalization.",
        *_camera_reading(m),
        f"* Oracle street accuracy {o['street_accuracy']:.3f}: near intersections the nearest map frame can "
        "lie on the crossing street, so a street label is ambiguous there even with the true position.",
    ]
    return "\n".join(lines)


def _camera_reading(m: dict) -> list[str]:
    """What turned the paper's test stage (camera only, in the LiDAR map) into one that works."""
    d, t = m["drives"], m.get("drives_tracked", {})
    lines = [
        f"* Camera-only localization in the LiDAR map, one frame at a time: the dense depth wedge as a "
        f"2.5D image (`depth25d_dense`) reaches street accuracy {d['depth25d_dense']['street_accuracy']:.3f} "
        f"(MED {d['depth25d_dense']['med_m']:.1f} m) — it is dense and reaches 40 m where the 16-ring scan "
        f"is sparse, so the two images differ in texture even where they see the same walls. Sampled at the "
        f"LiDAR's own beams × azimuth steps (`depth25d`), the same camera reaches "
        f"{d['depth25d']['street_accuracy']:.3f} (MED {d['depth25d']['med_m']:.1f} m, Recall@1 5 m "
        f"{d['depth25d']['recall1_5m']:.3f}): like-with-like images, no retraining, against a database "
        f"that also holds every map wedge cut with the camera turned by a few degrees "
        f"(`images.fov_yaw_offsets_deg`), since a 57° view of a place, unlike a 360° scan, changes with "
        f"the robot's heading there."]
    if "depth25d" in t:
        td, ti = t["depth25d"], t.get("depth25d_icp", {})
        lines.append(
            f"* Over the drive (`drives_tracked`: a Bayes filter over the map's views on the wheel "
            f"odometry, every street started with no prior) the camera alone reaches street accuracy "
            f"{td['street_accuracy']:.3f}, Recall@1 5 m {td['recall1_5m']:.3f}, MED {td['med_m']:.2f} m, "
            f"a lasting fix after {td['first_fix_m']:.1f} m on average"
            + (f"; registering its depth cloud to the matched map scan (`depth25d_icp`) brings MED to "
               f"{ti['med_m']:.2f} m (median {ti['median_m']:.2f} m)." if ti else ".")
            + " A single frame of a 57° camera holds too little to tell places apart; a few tens of metres "
              "of consistent matches along the odometry do.")
    return lines


def _robustness_section(rob: dict) -> list[str]:
    modes = list(rob["clear"])
    acc = pd.DataFrame({v: {m: rob[v][m]["street_accuracy"] for m in modes} for v in rob}).T
    med = pd.DataFrame({v: {m: rob[v][m]["med_m"] for m in modes} for v in rob}).T
    acc.index.name = med.index.name = "query drive"
    def holds(v: str, m: str) -> bool:
        return rob[v][m]["street_accuracy"] >= 0.97 and rob[v][m]["med_m"] <= rob[v]["oracle"]["med_m"] + 0.5

    ok = {m: all(holds(v, m) for v in rob) for m in modes if m != "oracle"}
    survivors = [m for m, good in ok.items() if good]
    worst = {m: min(rob, key=lambda v, m=m: rob[v][m]["street_accuracy"]) for m in modes if m != "oracle"}
    reading = [f"* Modes that keep street accuracy ≥ 0.97 and MED within 0.5 m of the oracle on every "
               f"variant: {', '.join(f'`{m}`' for m in survivors) if survivors else 'none'}."]
    for m in modes:
        if m in worst:
            v = worst[m]
            reading.append(f"* `{m}`: worst on `{v}` (street accuracy {rob[v][m]['street_accuracy']:.3f}, "
                           f"MED {rob[v][m]['med_m']:.2f} m).")
    return ["## Robustness (query drive under other conditions and sensor faults, clear map)",
            "Street accuracy:", _md_table(acc.reset_index()), "Mean error (MED, m):",
            _md_table(med.reset_index()), "\n".join(reading),
            "![Robustness](robustness_plots/robustness.png)"]


def _scale_section(knn_csv: Path) -> list[str]:
    """The K-NN scaling benchmark (``benchmarks/bench_knn.py``, committed figures)."""
    if not knn_csv.is_file():
        raise InputError(f"{knn_csv}: missing (python benchmarks/bench_knn.py --csv {knn_csv})")
    try:
        df = pd.read_csv(knn_csv)[["rows", "source", "index", "p50_ms", "p95_ms", "index_mib",
                                   "top1_agreement", "build_s"]]
    except (ValueError, KeyError) as exc:
        raise InputError(f"{knn_csv}: not the benchmark's table ({exc})") from None
    return ["## Scale: K-NN search against database size",
            "One query at a time, one thread, PCA-128 features (real `lidar` features of the map, "
            "synthetic streets beyond), brute force (exact) against scikit-learn's KD-tree and Faiss' HNSW "
            "graph; top-1 agreement is with brute force. Measured by `python benchmarks/bench_knn.py`, "
            "not by the pipeline.",
            _md_table(df), f"![K-NN scaling]({knn_csv.with_suffix('.png').relative_to(knn_csv.parents[1])})"]


def _document(sections: list[str], params: dict) -> str:
    """The report's sections, then the params every figure comes from."""
    listing = "```yaml\n" + yaml.safe_dump(params, sort_keys=False, default_flow_style=None).strip() + "\n```"
    return "\n\n".join([*sections, "## Params", listing]) + "\n"


RECORDED_COLUMNS = ("n_queries", "recall1_5m", "recall1_10m", "recall1_25m", "success_2m", "med_m",
                    "median_m", "p95_m", "first_fix_m")


def recorded_report(metrics: dict, params: dict) -> str:
    """The report of drives read from a recorded dataset (``data.source: kitti``): no streets,
    so no street accuracy and no Tables II–III; the place-recognition figures of every mode."""
    k = params["data"]["kitti"]
    one = k["map"] == k["query"]
    protocol = (f"one sequence, `{k['map']}`: its first frames the database, its later revisits the "
                f"queries (at least {k['revisit_gap_s']} s after the database, a database frame within "
                f"{k['revisit_m']} m)" if one else
                f"database: sequence `{k['map']}`; queries: sequence `{k['query']}`")
    rows = [{"protocol": pr, "mode": mode, **{c: v[c] for c in RECORDED_COLUMNS if c in v}}
            for pr, modes in metrics.items() for mode, v in modes.items()]
    sections = [
        "# streetloc report: recorded drives",
        f"Drives read from the KITTI dataset under `{k['root']}` (`data.source: kitti`). "
        f"{protocol[0].upper() + protocol[1:]}. "
        "The data has no streets: the figures are those that need none. Recall@1 within N m: the "
        "top-1 database frame lies within N m of the query's true position; MED: the mean error of "
        "the estimate (eq. 10); success: the share of estimates within 2 m; first fix: metres driven "
        "before the tracked estimate holds.",
        "## Place recognition and localization",
        _md_table(pd.DataFrame(rows).fillna("")),  # "": a figure the mode does not have
        "## Figures",
        "![LiDAR views](images/lidar_views.png)",
        "![Error CDF](evaluate/error_cdf.png)",
        "![Drives](simulate/drives.png)",
    ]
    return _document(sections, params)


def build_report(metrics_path: Path, per_street_path: Path, params_path: Path,
                 robustness_path: Path | None = None, knn_csv: Path | None = None) -> str:
    for path in (metrics_path, per_street_path, params_path):
        if not path.is_file():
            raise InputError(f"{path}: missing (run the evaluate stage first)")
    metrics = json.loads(metrics_path.read_text())
    params = yaml.safe_load(params_path.read_text())
    if params.get("data", {}).get("source", "simulate") != "simulate":
        return recorded_report(metrics, params)
    per_street = pd.read_csv(per_street_path)
    d = metrics["drives"]
    table3 = pd.DataFrame(
        [dict(zip(["Data", "Algorithms", "Accuracy", "Mean error", "MSE", "Amount of data"], row))
         for row in PAPER_TABLE_III]
        + [{"Data": f"ours, `{mode}`: {MODE_DATA[mode]}",
            "Algorithms": ALGORITHMS.get(mode, "CNN (Table I) + K-NN"),
            "Accuracy": f"{v['street_accuracy'] * 100:.2f} %", "Mean error": f"{v['med_m']:.2f} m",
            "MSE": f"{v['paper_mse']:.3f}", "Amount of data": f"{v['n_queries']} queries"}
           for mode, v in d.items()]
        + [{"Data": f"ours, tracked `{mode}`: {MODE_DATA[mode]}",
            "Algorithms": ALGORITHMS.get(mode, "CNN (Table I) + K-NN") + TRACKED_ALGORITHM,
            "Accuracy": f"{v['street_accuracy'] * 100:.2f} %", "Mean error": f"{v['med_m']:.2f} m",
            "MSE": f"{v['paper_mse']:.3f}", "Amount of data": f"{v['n_queries']} queries"}
           for mode, v in metrics.get("drives_tracked", {}).items()])
    full = []
    for protocol, modes in metrics.items():
        for mode, v in modes.items():
            full.append({"protocol": protocol, "mode": mode, **v})
    sections = [
        "# streetloc report",
        "Outdoor localization of a 4-wheel robot from 3D data, reproducing *Outdoor Localization of "
        "4-Wheels for Mobile Robot Using CNN with 3D Data* in a pybullet city. Generated by the `report` "
        "stage from `reports/metrics.json`; every figure comes from the params listed at the end.",
        "## Comparison (like the paper's Table III)",
        "Our rows: `drives` protocol (database: the map drive; queries: a separate drive 1 m to the side, "
        "half a spacing shifted, two streets driven the other way), one frame at a time; the `tracked` "
        "rows filter the same matches over the drive (`drives_tracked`, "
        "`streetloc/tracking/bayes_filter.py`). Accuracy: "
        "street classification. Mean error: MED (eq. 10). MSE: eq. 12 on the street votes (tracked: on "
        "the posterior's mass per street; see `streetloc/evaluation/metrics.py`).",
        _md_table(table3),
        SCAN_CONTEXT_NOTE,
        "## Reading",
        _reading(metrics),
        "## All metrics",
        _md_table(pd.DataFrame(full)),
        "## Per street (like the paper's Table II), `drives` protocol",
        *per_street_tables(per_street),
        *(_robustness_section(json.loads(robustness_path.read_text()))
          if robustness_path is not None and robustness_path.is_file() else []),
        *(_scale_section(knn_csv) if knn_csv is not None else []),
        "## Figures",
        "![Fig. 8-like panel](images/fig8_panel.png)",
        "![Error CDF](evaluate/error_cdf.png)",
        "![Confusion matrices](evaluate/confusion.png)",
        "![Estimated against true positions](evaluate/trajectories.png)",
        "![City and drives](simulate/city_map.png)",
        "![Conditions](simulate/conditions.png)",
    ]
    return _document(sections, params)


def run_report_stage(metrics_path: Path, per_street_path: Path, params_path: Path, robustness_path: Path,
                     knn_csv: Path, out: Path) -> None:
    if not robustness_path.is_file():
        raise InputError(f"{robustness_path}: missing (run the robustness_summary stage first)")
    atomic_write_text(out, build_report(metrics_path, per_street_path, params_path, robustness_path,
                                        knn_csv))
