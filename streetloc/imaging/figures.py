"""The paper's Fig. 8 panel (PNG): a frame's images side by side."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from streetloc.core.figures import save_figure


def lidar_views_panel(rows: list[tuple[str, np.ndarray]], path: Path) -> None:
    """The LiDAR 2.5D images of a few frames side by side: the images stage's figure for drives
    without a camera (no Fig. 8 to draw)."""
    fig, axes = plt.subplots(1, len(rows), figsize=(2.6 * len(rows), 2.9), squeeze=False)
    for ax, (label, img) in zip(axes[0], rows):
        ax.imshow(img)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(label, fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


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
    save_figure(fig, path)
