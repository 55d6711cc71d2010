"""Localization metrics (paper eq. 9–12, plus the field's Recall@1). Pure functions.

* ED (eq. 9): |S* − S|, the Euclidean distance between the estimated and the
  true position, metres.
* MED (eq. 10): E[ED], every query weighted equally (P(ED_i) = 1/n).
* MSE (eq. 11): E[ED²], m².
* ``paper_mse`` (eq. 12): (1/n) Σ (θ̂_i − θ_i)² with θ_i the one-hot vector of
  query i's true street and θ̂_i the K-NN's vote shares over the streets
  (for k = 1 a one-hot vector too); the squared difference is averaged over
  the streets, so the figure lies in [0, 2/n_streets]. This is our reading of
  the paper's Table II, whose "MSE" per street is a classification error of
  the predicted location, not a distance.
* Recall@1 within N m: the fraction of queries whose top-1 database frame
  lies within N m of the query's true position (Scan Context / PointNetVLAD
  evaluations).
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import f1_score


def error_distance(pred_xy: np.ndarray, true_xy: np.ndarray) -> np.ndarray:
    """Eq. 9 per query."""
    return np.linalg.norm(np.asarray(pred_xy, float) - np.asarray(true_xy, float), axis=-1)


def mean_error_distance(ed: np.ndarray) -> float:
    """Eq. 10."""
    return float(np.mean(ed))


def mean_square_error(ed: np.ndarray) -> float:
    """Eq. 11."""
    return float(np.mean(np.square(ed)))


def paper_mse(vote_shares: np.ndarray, true_onehot: np.ndarray) -> float:
    """Eq. 12 on street vote shares against one-hot truth (see the module docstring)."""
    return float(np.mean(np.square(np.asarray(vote_shares, float) - np.asarray(true_onehot, float))))


def recall_at_1(top1_true_distance_m: np.ndarray, within_m: float) -> float:
    return float(np.mean(np.asarray(top1_true_distance_m) <= within_m))


def localization_metrics(true_street: np.ndarray, pred_street: np.ndarray, ed: np.ndarray,
                         top1_true_distance_m: np.ndarray, vote_shares: np.ndarray,
                         true_onehot: np.ndarray) -> dict[str, float | int]:
    """Every figure of ``reports/metrics.json`` for one mode and protocol."""
    r = lambda v: round(float(v), 6)  # noqa: E731
    return {
        "n_queries": int(len(ed)),
        "street_accuracy": r(np.mean(np.asarray(true_street) == np.asarray(pred_street))),
        "macro_f1": r(f1_score(true_street, pred_street, average="macro", zero_division=0)),
        "paper_mse": r(paper_mse(vote_shares, true_onehot)),
        "med_m": r(mean_error_distance(ed)),
        "mse_m2": r(mean_square_error(ed)),
        "median_m": r(np.median(ed)),
        "p95_m": r(np.percentile(ed, 95)),
        "recall1_5m": r(recall_at_1(top1_true_distance_m, 5.0)),
        "recall1_10m": r(recall_at_1(top1_true_distance_m, 10.0)),
        "recall1_25m": r(recall_at_1(top1_true_distance_m, 25.0)),
        "success_2m": r(np.mean(ed < 2.0)),
    }
