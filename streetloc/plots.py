"""Figures (PNG) of the simulated city and the recorded drives."""

from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from streetloc.io import read_depth_png, read_pcd  # noqa: E402
from streetloc.world import CityLayout  # noqa: E402

# No software-version or date metadata: figures must be byte-identical across runs.
PNG_METADATA = {"Software": None}
_FOOTPRINT_COLORS = {"building": "#8c6d5a", "sidewalk": "#d8d6cf", "car": "#4a6fa5",
                     "obstacle": "#e8641b", "tree_crown": "#3f8f3a", "bench": "#7a5230",
                     "bin": "#2f6b3a", "lamp": "#333333", "marking": "#e5d34a"}


def _save(fig: plt.Figure, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, metadata=PNG_METADATA)
    plt.close(fig)


def draw_city(ax: plt.Axes, layout: CityLayout) -> None:
    """Top-down footprints of the city's parts."""
    for part in layout.parts:
        color = _FOOTPRINT_COLORS.get(part.category)
        if color is None:
            continue
        x, y, _ = part.position
        if part.shape == "box":
            ax.add_patch(Rectangle((x - part.size[0], y - part.size[1]), 2 * part.size[0],
                                   2 * part.size[1], color=color, lw=0))
        else:
            ax.add_patch(Circle((x, y), part.size[0], color=color, lw=0))
    for st in layout.streets:
        (x, y), = st.to_world([layout.size * 0.12], [0.0])
        ax.annotate(f"{st.index}: {st.name}", (x, y), fontsize=7, ha="center", va="center",
                    rotation=0 if st.axis == "x" else 90,
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.set_xlim(-2, layout.size + 2)
    ax.set_ylim(-2, layout.size + 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def city_map_figure(layout: CityLayout, poses: dict[str, pd.DataFrame], path: Path) -> None:
    """Top-down map of the city with every drive's recorded frames."""
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    draw_city(ax, layout)
    styles = {"map": ("#1f77b4", "o"), "query": ("#d62728", "x")}
    for name, df in poses.items():
        color, marker = styles.get(name, ("black", "."))
        ax.scatter(df["x"], df["y"], s=3, c=color, marker=marker, lw=0.5,
                   label=f"{name} drive ({len(df)} frames, {df['condition'].iloc[0] if len(df) else '-'})")
    ax.legend(loc="upper right", fontsize=7, markerscale=3)
    ax.set_title("City and recorded drives (top view)")
    fig.tight_layout()
    _save(fig, path)


def lidar_top_view(ax: plt.Axes, points: np.ndarray, max_range: float) -> None:
    """Bird's-eye view of one scan in the sensor frame, coloured by height."""
    order = np.argsort(points[:, 2], kind="stable")  # ties drawn in the same order everywhere
    ax.scatter(points[order, 0], points[order, 1], c=points[order, 2], s=0.4, cmap="viridis",
               vmin=-1.0, vmax=4.0)
    ax.plot([0], [0], "r^", ms=5)
    ax.set_xlim(-max_range, max_range)
    ax.set_ylim(-max_range, max_range)
    ax.set_aspect("equal")


def street_panel_figure(raw_drive: Path, poses: pd.DataFrame, street: int, street_name: str,
                        depth_max: float, path: Path) -> None:
    """Sample RGB, depth and LiDAR top view of the middle frame recorded on a street."""
    rows = poses[poses["street"] == street]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
    if len(rows):
        row = rows.iloc[len(rows) // 2]
        name = f"{int(row['frame']):06d}"
        rgb = cv2.cvtColor(cv2.imread(str(raw_drive / "rgb" / f"{name}.png")), cv2.COLOR_BGR2RGB)
        depth = read_depth_png(raw_drive / "depth" / f"{name}.png")
        points = read_pcd(raw_drive / "lidar" / f"{name}.pcd")
        axes[0].imshow(rgb)
        axes[0].set_title("RGB")
        im = axes[1].imshow(np.where(depth > 0, depth, np.nan), cmap="magma_r", vmin=0, vmax=depth_max)
        fig.colorbar(im, ax=axes[1], fraction=0.046, label="depth [m] (white: no reading)")
        axes[1].set_title("Depth")
        lidar_top_view(axes[2], points, 20.0)
        axes[2].set_title(f"LiDAR top view ({len(points)} points)")
        for ax in axes[:2]:
            ax.axis("off")
        fig.suptitle(f"Street {street}: {street_name} — frame {name}, s = {row['s_m']:.1f} m")
    fig.tight_layout()
    _save(fig, path)


def conditions_figure(captures: dict, depth_max: float, lidar_range: float, path: Path) -> None:
    """The same pose under every condition: RGB, depth and LiDAR top view per row."""
    fig, axes = plt.subplots(len(captures), 3, figsize=(9, 3 * len(captures)))
    for row, (name, cap) in zip(axes, captures.items()):
        row[0].imshow(cap.rgb)
        row[0].set_ylabel(name)
        row[0].set_xticks([])
        row[0].set_yticks([])
        row[1].imshow(np.where(cap.depth_m > 0, cap.depth_m, np.nan), cmap="magma_r", vmin=0, vmax=depth_max)
        row[1].axis("off")
        lidar_top_view(row[2], cap.points, min(20.0, lidar_range))
        row[2].set_title(f"{len(cap.points)} LiDAR points", fontsize=8)
    axes[0][0].set_title("RGB")
    axes[0][1].set_title("depth (white: no reading)")
    fig.tight_layout()
    _save(fig, path)


def fig8_panel(rows: list, path: Path) -> None:
    """Like the paper's Fig. 8: per street, RGB, depth, IHS fusion, LiDAR 2.5D and depth-2.5D
    (as ``images.depth_sampling`` makes it, and dense)."""
    titles = ["RGB", "depth", "IHS fusion", "LiDAR 2.5D", "LiDAR 2.5D (camera view)", "depth-2.5D",
              "depth-2.5D (dense)"]
    fig, axes = plt.subplots(len(rows), len(titles), figsize=(2.2 * len(titles), 2.4 * len(rows)),
                             squeeze=False)
    for ax_row, (label, rgb, depth, imgs) in zip(axes, rows):
        panels = [rgb, np.where(depth > 0, depth, np.nan), imgs["fusion"], imgs["lidar25d"],
                  imgs["lidar25d_fov"], imgs["depth25d"], imgs["depth25d_dense"]]
        for ax, img, title in zip(ax_row, panels, titles):
            if img.ndim == 2:
                ax.imshow(img, cmap="magma_r")
            else:
                ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(title, fontsize=8)
        ax_row[0].set_ylabel(label, fontsize=7)
    fig.tight_layout()
    _save(fig, path)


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
    _save(fig, path)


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
    _save(fig, path)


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
    _save(fig, path)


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
    _save(fig, path)
