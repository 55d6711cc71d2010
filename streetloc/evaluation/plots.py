"""Figures (PNG) of the localization results: street confusion, trajectories, error CDFs and
the robustness sweep."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from streetloc.core.figures import save_figure
from streetloc.sim.figures import draw_city
from streetloc.sim.world import CityLayout


def confusion_figure(tables: dict, path: Path) -> None:
    """Street confusion matrix (rows: true street, columns: predicted) per mode."""
    fig, axes = plt.subplots(1, len(tables), figsize=(3.0 * len(tables), 3.2), squeeze=False)
    for ax, (mode, t) in zip(axes[0], tables.items()):
        streets = sorted(set(t["true_street"]) | set(t["pred_street"]))
        m = pd.crosstab(t["true_street"], t["pred_street"]).reindex(index=streets, columns=streets,
                                                                      fill_value=0).to_numpy()
        ax.imshow(m, cmap="Blues")
        for i in range(len(streets)):
            for j in range(len(streets)):
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if m[i, j] > m.max() / 2 else "black")
        ax.set_xticks(range(len(streets)), streets)
        ax.set_yticks(range(len(streets)), streets)
        acc = (t["true_street"] == t["pred_street"]).mean()
        ax.set_title(f"{mode} ({acc:.1%})", fontsize=9)
        ax.set_xlabel("predicted street")
    axes[0][0].set_ylabel("true street")
    fig.tight_layout()
    save_figure(fig, path)


def trajectory_map_figure(layout: CityLayout, tables: dict, path: Path) -> None:
    """Per mode: true query positions (grey) and the estimates coloured by their error."""
    fig, axes = plt.subplots(1, len(tables), figsize=(3.6 * len(tables), 3.9), squeeze=False)
    for ax, (mode, t) in zip(axes[0], tables.items()):
        draw_city(ax, layout)
        for text in list(ax.texts):
            text.remove()
        ax.scatter(t["true_x"], t["true_y"], s=1, c="0.5")
        sc = ax.scatter(t["pred_x"], t["pred_y"], s=2, c=np.clip(t["error_m"], 0, 20), cmap="turbo",
                        vmin=0, vmax=20)
        ax.set_title(f"{mode}: mean error {t['error_m'].mean():.2f} m", fontsize=9)
    fig.colorbar(sc, ax=axes[0].tolist(), fraction=0.02, label="error [m] (clipped at 20)")
    save_figure(fig, path)


def error_cdf_figure(tables: dict, path: Path) -> None:
    """Cumulative distribution of the position error per mode."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for mode, t in tables.items():
        e = np.sort(t["error_m"].to_numpy())
        ax.plot(e, np.arange(1, len(e) + 1) / len(e), label=mode)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("position error [m]")
    ax.set_ylabel("fraction of queries")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def robustness_figure(data: dict, path: Path) -> None:
    """Street accuracy and mean error per mode against the query drive's condition or fault."""
    variants = list(data)
    modes = list(data[variants[0]])
    fig, axes = plt.subplots(2, 1, figsize=(max(7, 0.7 * len(variants)), 7), sharex=True)
    for mode in modes:
        axes[0].plot(variants, [data[v][mode]["street_accuracy"] for v in variants], marker="o", label=mode)
        axes[1].plot(variants, [data[v][mode]["med_m"] for v in variants], marker="o", label=mode)
    axes[0].set_ylabel("street accuracy")
    axes[1].set_ylabel("mean error (MED) [m]")
    axes[1].set_yscale("log")
    axes[1].tick_params(axis="x", rotation=45)
    axes[0].legend(fontsize=7, ncol=4)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
