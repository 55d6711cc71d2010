"""Per-query tables read back and summarised: metrics, per-street rows, error CDFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.core.io import InputError
from streetloc.core.protocols import NO_STREET
from streetloc.evaluation.metrics import error_distance, localization_metrics, paper_mse
from streetloc.sim.world import street_name
from streetloc.tracking.bayes_filter import first_fix_m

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


# The figures that score the street: none where the data has no streets (NO_STREET).
STREET_METRICS = ("street_accuracy", "macro_f1", "paper_mse")


def table_metrics(t: pd.DataFrame) -> dict:
    """The metrics of a per-query table; a tracked one (with ``segment``) adds ``first_fix_m``.
    Queries recorded where there are no streets (every ``true_street`` NO_STREET) get no
    street figures: every estimate would be on the one "street", a right answer by construction."""
    ed = error_distance(t[["pred_x", "pred_y"]].to_numpy(), t[["true_x", "true_y"]].to_numpy())
    shares, onehot = _votes(t)
    out = localization_metrics(t["true_street"].to_numpy(), t["pred_street"].to_numpy(), ed,
                               t["top1_true_distance_m"].to_numpy(), shares, onehot)
    if (t["true_street"].to_numpy() == NO_STREET).all():
        out = {k: v for k, v in out.items() if k not in STREET_METRICS}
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


HEADLINE_MODES = ("paper", "lidar", "lidar_icp", "lidar_retrieval", "lidar_retrieval_rerank",
                  "lidar_union_rerank", "depth25d", "depth25d_icp", "depth25d_rerank", "scancontext")
HEADLINE_KEYS = ("street_accuracy", "recall1_5m", "med_m")  # those a mode's metrics have


def headline_metrics(metrics: dict) -> dict:
    """The handful of figures a user compares between experiments (``dvc exp show``,
    ``dvc metrics diff``): the headline modes' street accuracy, Recall@1 within 5 m and MED, one
    frame at a time (``drives``) and tracked; the rest stays in ``metrics.json``."""
    def headline(m: dict) -> dict:
        return {k: m[k] for k in HEADLINE_KEYS if k in m}

    return {protocol: {mode: headline(metrics[protocol][mode])
                       for mode in HEADLINE_MODES if mode in metrics.get(protocol, {})}
            for protocol in ("drives", TRACKED)}

