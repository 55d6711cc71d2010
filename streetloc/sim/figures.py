"""Figures (PNG) of the simulated city and the recorded drives: the city map, one panel per
street, the sensors under each condition."""

from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from streetloc.core.figures import save_figure
from streetloc.core.io import read_depth_png, read_pcd
from streetloc.sim.world import CityLayout

_FOOTPRINT_COLORS = {"building": "#8c6d5a", "sidewalk": "#d8d6cf", "car": "#4a6fa5",
                     "obstacle": "#e8641b", "tree_crown": "#3f8f3a", "bench": "#7a5230",
                     "bin": "#2f6b3a", "lamp": "#333333", "marking": "#e5d34a"}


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
    save_figure(fig, path)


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
    save_figure(fig, path)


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
    save_figure(fig, path)
