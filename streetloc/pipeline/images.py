"""The ``images`` stage: every recorded frame of both drives → the CNN's images
(:mod:`streetloc.imaging.frames`), and the paper's Fig. 8 panel."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from streetloc.config.params import ExecutorParams, ImagesParams
from streetloc.core.executor import open_executor
from streetloc.imaging.frames import load_frame, make_images
from streetloc.imaging.kinds import KINDS


def run_images_stage(p: ImagesParams, raw_dir: Path, out_dir: Path, reports_dir: Path,
                     executor: ExecutorParams | None = None,
                     sensors: tuple[str, ...] = ("lidar", "camera")) -> None:
    """Everything the ``images`` stage writes for drives recorded with ``sensors``, each output
    replaced atomically; the frames run on ``executor`` (None: local processes), connected
    before anything is written."""
    from streetloc.core.io import atomic_dir
    from streetloc.imaging.figures import fig8_panel, lidar_views_panel

    with open_executor(executor) as ex, atomic_dir(out_dir) as tmp_out:
        ex.check_shared(tmp_out)
        indexes = make_images(raw_dir, tmp_out, p, ex, sensors)
        with atomic_dir(reports_dir) as tmp_reports:
            idx = indexes["map"]
            if "camera" not in sensors:  # no Fig. 8 without a camera: the LiDAR views of five frames
                picks = idx.iloc[[int(i) for i in np.linspace(0, len(idx) - 1, 5)]]
                views = [(f"map frame {int(r['frame'])}",
                          cv2.cvtColor(cv2.imread(str(tmp_out / "map" / r["lidar25d"])), cv2.COLOR_BGR2RGB))
                         for _, r in picks.iterrows()]
                lidar_views_panel(views, tmp_reports / "lidar_views.png")
                return
            rows = []
            for street in sorted(idx["street"].unique()):
                sub = idx[idx["street"] == street]
                row = sub.iloc[len(sub) // 2]
                frame = int(row["frame"])
                _, rgb, depth, _ = load_frame(raw_dir / "map", frame)
                imgs = {k: cv2.cvtColor(cv2.imread(str(tmp_out / "map" / row[k])), cv2.COLOR_BGR2RGB)
                        for k in KINDS}
                rows.append((f"Street {street}: {row['street_name']} (frame {frame})", rgb, depth, imgs))
            fig8_panel(rows, tmp_reports / "fig8_panel.png")
