"""The ``evaluate`` stage's logic: per-query tables → metrics, per-street table, plot data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.io import InputError, atomic_dir, atomic_write_text, to_json
from streetloc.localize import MODES, TRACKED_MODES
from streetloc.metrics import error_distance, localization_metrics, paper_mse
from streetloc.protocols import PROTOCOLS
from streetloc.track import first_fix_m
from streetloc.world import generate_city, street_name

TRACKED = "drives_tracked"  # the protocol key of the tracked modes (the drives protocol, filtered)


def read_queries(queries_dir: Path, protocol: str, mode: str) -> pd.DataFrame:
    path = queries_dir / f"{protocol}_{mode}.csv"
    if not path.is_file():
        raise InputError(f"{path}: missing (run the localize stage first)")
    return pd.read_csv(path)


def read_tracked(tracked_dir: Path, mode: str) -> pd.DataFrame:
    path = tracked_dir / f"{mode}.csv"
    if not path.is_file():
        raise InputError(f"{path}: missing (run the track stage first)")
    return pd.read_csv(path)


def _votes(t: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    cols = sorted(c for c in t.columns if c.startswith("vote_street_"))
    streets = np.array([int(c.rsplit("_", 1)[1]) for c in cols])
    return t[cols].to_numpy(), (t["true_street"].to_numpy()[:, None] == streets[None, :]).astype(float)


def table_metrics(t: pd.DataFrame) -> dict:
    """The metrics of a per-query table; a tracked one (with ``segment``) adds ``first_fix_m``."""
    ed = error_distance(t[["pred_x", "pred_y"]].to_numpy(), t[["true_x", "true_y"]].to_numpy())
    shares, onehot = _votes(t)
    out = localization_metrics(t["true_street"].to_numpy(), t["pred_street"].to_numpy(), ed,
                               t["top1_true_distance_m"].to_numpy(), shares, onehot)
    if "segment" in t.columns:
        fix = first_fix_m(t["segment"].to_numpy(), t[["true_x", "true_y"]].to_numpy(), ed)
        out["first_fix_m"] = round(fix, 6)
    return out


def per_street_rows(protocol: str, mode: str, t: pd.DataFrame) -> list[dict]:
    rows = []
    shares, onehot = _votes(t)
    for street in sorted(t["true_street"].unique()):
        m = (t["true_street"] == street).to_numpy()
        sub = t[m]
        rows.append({"protocol": protocol, "mode": mode, "street": int(street),
                     "street_name": street_name(int(street)), "n_queries": int(m.sum()),
                     "street_accuracy": round(float((sub["pred_street"] == street).mean()), 6),
                     "paper_mse": round(paper_mse(shares[m], onehot[m]), 6),
                     "med_m": round(float(sub["error_m"].mean()), 6)})
    return rows


def error_cdf(errors: np.ndarray, points: int = 200) -> pd.DataFrame:
    e = np.sort(errors)
    grid = np.unique(np.quantile(e, np.linspace(0, 1, points)))
    return pd.DataFrame({"error_m": np.round(grid, 4),
                         "fraction": np.round(np.searchsorted(e, grid, side="right") / len(e), 6)})


def run_evaluate_stage(queries_dir: Path, tracked_dir: Path, metrics_path: Path, per_street_path: Path,
                       plots_dir: Path, world_params) -> None:
    """metrics.json, per_street.csv and the plots (error CDFs, confusions, trajectory map);
    the tracked modes under the protocol key ``drives_tracked``."""
    from streetloc.plots import confusion_figure, error_cdf_figure, trajectory_map_figure

    metrics: dict = {}
    per_street: list[dict] = []
    tables = {(pr, m): read_queries(queries_dir, pr, m) for pr in PROTOCOLS for m in MODES}
    tables.update({(TRACKED, m): read_tracked(tracked_dir, m) for m in TRACKED_MODES})
    with atomic_dir(plots_dir) as tmp:
        (tmp / "cdf").mkdir()
        (tmp / "confusion").mkdir()
        for (protocol, mode), t in tables.items():
            metrics.setdefault(protocol, {})[mode] = table_metrics(t)
            per_street += per_street_rows(protocol, mode, t)
            if protocol in ("drives", TRACKED):
                name = mode if protocol == "drives" else f"tracked_{mode}"
                cdf = error_cdf(t["error_m"].to_numpy())
                atomic_write_text(tmp / "cdf" / f"{name}.csv", cdf.to_csv(index=False))
                atomic_write_text(tmp / "confusion" / f"{name}.csv",
                                  t[["true_street", "pred_street"]].rename(
                                      columns={"true_street": "actual", "pred_street": "predicted"}
                                  ).to_csv(index=False))
        drives = {m: tables[("drives", m)] for m in MODES}
        confusion_figure(drives, tmp / "confusion.png")
        error_cdf_figure(drives, tmp / "error_cdf.png")
        trajectory_map_figure(generate_city(world_params), drives, tmp / "trajectories.png")
    atomic_write_text(metrics_path, to_json(metrics))
    atomic_write_text(per_street_path, pd.DataFrame(per_street).to_csv(index=False))
