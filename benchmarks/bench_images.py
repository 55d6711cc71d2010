"""Benchmark of the ``images`` transforms (prints figures; not a test).

Per-frame time of each transform on one core, medians over recorded frames of
the map drive (``data/raw/map`` must exist: run ``dvc repro simulate``):

    python benchmarks/bench_images.py [--frames 100] [--against REV]

``--against REV`` then times the LiDAR scan → 2.5D image (noise filter off and on) of
this checkout's ``streetloc/imaging/pca25d.py`` against git revision REV's, frame by frame
taking turns, and checks that both give the same bytes.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from streetloc.config.params import load_params
from streetloc.imaging.depth25d import depth_to_25d_image, lidar_in_camera_view
from streetloc.imaging.frames import frame_images, image_specs, load_frame
from streetloc.imaging.ihs import fuse_rgbd
from streetloc.imaging.kinds import turned_view_kind
from streetloc.imaging.pca25d import NoiseSpec, lidar_to_25d_image


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--raw", default="data/raw/map")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--against", metavar="REV", help="a git revision whose pca25d.py to time side by side")
    args = ap.parse_args()
    raw = Path(args.raw)
    s = image_specs(load_params(args.params).images, json.loads((raw / "sensors.json").read_text()))
    off = NoiseSpec(enabled=False)
    n_total = sum(1 for _ in (raw / "lidar").iterdir())
    step = max(1, n_total // args.frames)
    frames = [load_frame(raw, f)[:3] for f in range(0, n_total, step)][: args.frames]
    view = replace(s.raster, forward=s.axes == "heading")
    cases = {
        f"LiDAR scan -> 2.5D ({s.axes}, noise filter off)":
            lambda p, rgb, d: lidar_to_25d_image(p, s.axes, ground=s.ground, beams=s.beams, noise=off,
                                                 raster=s.raster),
        f"LiDAR scan -> 2.5D ({s.axes}, noise filter on)":
            lambda p, rgb, d: lidar_to_25d_image(p, s.axes, ground=s.ground, beams=s.beams, noise=s.noise,
                                                 raster=s.raster),
        "LiDAR scan -> 2.5D (pca, noise filter off)":
            lambda p, rgb, d: lidar_to_25d_image(p, "pca", ground=s.ground, beams=s.beams, noise=off,
                                                 raster=s.raster),
        "PCA noise filter alone (the difference)": None,
        "IHS fusion 224x224":
            lambda p, rgb, d: fuse_rgbd(rgb, d, depth_min_m=s.camera.depth_min_m,
                                        depth_max_m=s.camera.depth_max_m, mode=s.fusion_mode,
                                        weight=s.fusion_weight),
        f"depth -> 2.5D (stride {s.depth_stride}, noise filter on)":
            lambda p, rgb, d: depth_to_25d_image(d, s.camera, s.axes, ground=s.ground, noise=s.noise,
                                                 raster=view, stride=s.depth_stride),
        "LiDAR cut to camera view -> 2.5D":
            lambda p, rgb, d: lidar_to_25d_image(lidar_in_camera_view(p, s.camera), s.axes, ground=s.ground,
                                                 beams=s.beams, noise=s.noise, raster=view),
        # What images.fov_yaw_offsets_deg adds per map frame: this, twice per offset.
        "the same, camera turned by 5° (a turned wedge)":
            lambda p, rgb, d: frame_images(p, None, None, s, (turned_view_kind("lidar25d_fov", 5.0),)),
    }
    medians = {}
    for name, fn in cases.items():
        if fn is None:
            continue
        times = []
        for p, rgb, d in frames[:5]:  # warm-up, not timed: the first calls pay for numpy's set-up
            fn(p, rgb, d)
        for p, rgb, d in frames:
            t0 = time.perf_counter()
            fn(p, rgb, d)
            times.append(time.perf_counter() - t0)
        medians[name] = statistics.median(times) * 1000
    on = next(k for k in medians if "noise filter on" in k and k.startswith("LiDAR scan"))
    offk = next(k for k in medians if "noise filter off" in k and s.axes in k)
    medians["PCA noise filter alone (the difference)"] = medians[on] - medians[offk]
    mean_pts = statistics.mean(len(p) for p, _, _ in frames)
    print(f"images transforms, one core, median ms per frame over {len(frames)} frames "
          f"({mean_pts:.0f} LiDAR points on average):")
    for name in cases:
        print(f"  {name:<48s} {medians[name]:7.2f} ms")
    print("  goals: scan -> 2.5D <= 2 ms, fusion <= 2 ms")
    if args.against:
        against_revision(args.against, [p for p, _, _ in frames], s)


def _module_at(rev: str, name: str):
    """``streetloc/imaging/pca25d.py`` as of git revision ``rev``, imported under ``name``."""
    source = subprocess.run(["git", "show", f"{rev}:streetloc/imaging/pca25d.py"], capture_output=True,
                            text=True,
                            check=True).stdout
    path = Path(tempfile.mkdtemp(prefix="bench_images_")) / f"{name}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def against_revision(rev: str, scans: list, s) -> None:
    """The LiDAR 2.5D image of this checkout against ``rev``'s, frame by frame taking turns."""
    import streetloc.imaging.pca25d as here

    old = _module_at(rev, "pca25d_at_rev")
    print(f"LiDAR scan -> 2.5D, this checkout against {rev}, taking turns, median ms per frame:")
    for noise_on in (False, True):
        times: dict[str, list[float]] = {"here": [], rev: []}
        same = True
        for points in scans:
            images = {}
            for key, mod in (("here", here), (rev, old)):
                noise = mod.NoiseSpec(**vars(s.noise)) if noise_on else mod.NoiseSpec(enabled=False)
                kw = dict(ground=mod.GroundSpec(**vars(s.ground)), beams=mod.BeamPattern(**vars(s.beams)),
                          noise=noise, raster=mod.RasterSpec(**vars(s.raster)))
                t0 = time.perf_counter()
                images[key] = mod.lidar_to_25d_image(points, s.axes, **kw)
                times[key].append(time.perf_counter() - t0)
            same &= images["here"].tobytes() == images[rev].tobytes()
        med = {k: statistics.median(v) * 1000 for k, v in times.items()}
        print(f"  noise filter {'on ' if noise_on else 'off'}: {rev} {med[rev]:.2f} ms, this checkout "
              f"{med['here']:.2f} ms ({med[rev] / med['here']:.2f}x); same bytes on all "
              f"{len(scans)} frames: {same}")


if __name__ == "__main__":
    main()
