"""Figures (PNG) of the localization results: street confusion, trajectories, error CDFs and
the robustness sweep. Panels per mode are laid out on a grid of at most ``MAX_COLUMNS`` columns
and every figure's size follows from its data (panels, streets, modes, variants), so each panel
stays readable at 100 % zoom however many modes there are."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402

from streetloc.core.figures import save_figure
from streetloc.sim.figures import draw_city
from streetloc.sim.world import CityLayout

MAX_COLUMNS = 4  # four 3.5-4 in panels at the figures' 110 dpi: 1500-1700 px, about a screen's width


def grid_shape(n: int, max_columns: int = MAX_COLUMNS) -> tuple[int, int]:
    """(rows, columns) for ``n`` panels: as few rows as ``max_columns`` allows, the panels then
    spread evenly over them (10 → 3 × 4, 5 → 2 × 3) so the last row is not left nearly empty."""
    rows = max(1, math.ceil(n / max_columns))
    return rows, max(1, math.ceil(n / rows))


def _panel_grid(n: int, panel_w: float, panel_h: float, **kwargs) -> tuple[plt.Figure, list[plt.Axes]]:
    """A figure of ``n`` panels of ``panel_w`` × ``panel_h`` inches on ``grid_shape(n)``; the
    grid's unused cells removed."""
    rows, cols = grid_shape(n)
    fig, axes = plt.subplots(rows, cols, figsize=(cols * panel_w, rows * panel_h), squeeze=False, **kwargs)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.remove()
    return fig, flat[:n]


def street_label(street: int, names: dict[int, str] | None) -> str:
    """``"1 Cedar Avenue"`` where the street's name is known, else its number."""
    return f"{street} {names[street]}" if names and street in names else str(street)


def confusion_figure(tables: dict, path: Path, street_names: dict[int, str] | None = None) -> None:
    """Street confusion matrix (rows: true street, columns: predicted) per mode, one panel per
    mode on a grid. Every panel has the same streets (all that any mode saw or predicted), the
    rows labelled with the streets' numbers and names, the columns with their numbers."""
    streets = sorted(set().union(*(set(t["true_street"]) | set(t["pred_street"]) for t in tables.values())))
    labels = [street_label(s, street_names) for s in streets]
    label_w = 0.06 * max(len(s) for s in labels)  # inches the row labels take at fontsize 8
    side = max(2.4, 0.6 * len(streets))  # the matrix, square: its cells at least 0.6 in
    fig, axes = _panel_grid(len(tables), side + label_w + 0.5, side + 0.9)
    cols = grid_shape(len(tables))[1]
    for k, (ax, (mode, t)) in enumerate(zip(axes, tables.items())):
        m = pd.crosstab(t["true_street"], t["pred_street"]).reindex(index=streets, columns=streets,
                                                                      fill_value=0).to_numpy()
        ax.imshow(m, cmap="Blues", vmin=0)
        for i in range(len(streets)):
            for j in range(len(streets)):
                ax.text(j, i, str(m[i, j]), ha="center", va="center", fontsize=9,
                        color="white" if m[i, j] > m.max() / 2 else "black")
        ax.set_xticks(range(len(streets)), [str(s) for s in streets], fontsize=8)
        ax.set_yticks(range(len(streets)), labels, fontsize=8)
        acc = (t["true_street"] == t["pred_street"]).mean()
        ax.set_title(f"{mode} ({acc:.1%})", fontsize=10)
        ax.set_xlabel("predicted street", fontsize=8)
        if k % cols == 0:
            ax.set_ylabel("true street", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def trajectory_map_figure(layout: CityLayout, tables: dict, path: Path) -> None:
    """Per mode, one panel on a grid: the city, the true query positions (grey) and the
    estimates coloured by their error, on one colour scale shared by every panel."""
    fig, axes = _panel_grid(len(tables), 3.45, 3.35, layout="constrained")
    for ax, (mode, t) in zip(axes, tables.items()):
        draw_city(ax, layout)
        for text in list(ax.texts):
            text.remove()
        ax.scatter(t["true_x"], t["true_y"], s=1.5, c="0.5")
        sc = ax.scatter(t["pred_x"], t["pred_y"], s=3, c=np.clip(t["error_m"], 0, 20), cmap="turbo",
                        vmin=0, vmax=20)
        ax.set_title(f"{mode}: mean error {t['error_m'].mean():.2f} m", fontsize=10)
    fig.colorbar(sc, ax=axes, shrink=0.6, aspect=40, label="error [m] (clipped at 20)")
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


def _metres(v: float) -> str:
    """A MED for a heatmap cell: 4 characters from 0.01 m to 99.9 m."""
    return f"{v:.2f}" if v < 10 else f"{v:.1f}"


def _heatmap(ax: plt.Axes, values: np.ndarray, rows: list[str], columns: list[str], cmap: str,
             norm: Normalize, fmt, title: str, colorbar_label: str) -> None:
    """``values`` (rows × columns) as coloured cells with each value written in its cell (white
    on the colour map's dark end, black on its light end); a white rule after a leading
    ``clear`` column (the reference run) and between rows of different groups (``@tracked``).
    Values outside ``norm``'s range take its end colours but are written as they are."""
    shown = np.clip(values, norm.vmin, norm.vmax)
    image = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto", interpolation="nearest")
    colours = plt.get_cmap(cmap)(norm(shown))
    luminance = colours[..., :3] @ np.array([0.299, 0.587, 0.114])
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            ax.text(j, i, fmt(values[i, j]), ha="center", va="center", fontsize=7,
                    color="white" if luminance[i, j] < 0.5 else "black")
    ax.set_xticks(range(len(columns)), columns, rotation=45, ha="right", rotation_mode="anchor", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.tick_params(length=0)
    if columns and columns[0] == "clear":
        ax.axvline(0.5, color="white", lw=3)
    for i in range(1, len(rows)):
        if ("@" in rows[i]) != ("@" in rows[i - 1]):
            ax.axhline(i - 0.5, color="white", lw=3)
    ax.set_title(title, fontsize=10, loc="left")
    ax.figure.colorbar(image, ax=ax, fraction=0.02, pad=0.01, label=colorbar_label)


def robustness_heatmap_size(n_modes: int, n_variants: int) -> tuple[float, float]:
    """The robustness figure's size in inches: 0.5 in per variant column and 0.28 in per mode
    row in each of its two heatmaps, plus the room their labels and colour bars take."""
    return 2.6 + 0.5 * n_variants, 2 * (1.5 + 0.28 * n_modes)


def robustness_figure(data: dict, path: Path) -> None:
    """``robustness_heatmaps(data)`` saved to ``path``."""
    save_figure(robustness_heatmaps(data), path)


def robustness_heatmaps(data: dict) -> plt.Figure:
    """Street accuracy and mean error (MED) of every mode under every query-drive variant: two
    annotated heatmaps, modes as rows and variants as columns (the clear run first, set off by a
    rule), each cell carrying its value.

    A heatmap rather than lines or small multiples: the variants are categories (a fog density
    next to a rain rate), so lines between them draw trends that do not exist, and more than ten
    modes need more line colours than can be told apart; small multiples would put each mode on
    its own axes, to be compared across panels by reading their scales. In a heatmap a row
    shows which conditions break a mode and a column which modes survive a condition, and the
    written values make every number as readable as in the report's tables. Street accuracy on
    viridis over [0, 1]; MED on reversed viridis over a log scale (it spans centimetres to tens
    of metres), so in both a bright cell is a good result."""
    variants = [v for v in data if v == "clear"] + [v for v in data if v != "clear"]
    modes = list(data[variants[0]])
    acc = np.array([[data[v][m]["street_accuracy"] for v in variants] for m in modes], dtype=float)
    med = np.array([[data[v][m]["med_m"] for v in variants] for m in modes], dtype=float)
    positive = med[med > 0]  # NaN compares False: left out
    lo = max(float(positive.min()) if positive.size else 0.01, 1e-3)
    hi = max(float(positive.max()) if positive.size else 0.0, 10 * lo)
    fig, axes = plt.subplots(2, 1, figsize=robustness_heatmap_size(len(modes), len(variants)),
                             layout="constrained")
    _heatmap(axes[0], acc, modes, variants, "viridis", Normalize(0.0, 1.0), lambda v: f"{v:.3f}",
             "Street accuracy", "street accuracy")
    _heatmap(axes[1], med, modes, variants, "viridis_r", LogNorm(lo, hi), _metres,
             "Mean error (MED) [m]", "MED [m], log scale")
    return fig
