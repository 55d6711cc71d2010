"""Benchmark of the depth image resampled at the LiDAR's beams (prints figures; not a test).

Median ms per frame, one thread, of ``depth_to_beam_points`` and of
``beam_sampled_depth_to_25d_image`` (and, for comparison, of the dense
``depth_to_25d_image``), over ``--frames`` depth images of the recorded query
drive (``data/raw/query/depth/*.png`` with its ``sensors.json``) or, where that
drive has not been recorded, over depth images rendered along a small street of
boxes with the project's camera:

    python benchmarks/bench_beams.py [--frames 50] [--tolerance-deg 0.3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from streetloc.config.params import Params, load_params
from streetloc.core.io import read_depth_png
from streetloc.imaging.depth25d import (
    beam_sampled_depth_to_25d_image,
    depth_to_25d_image,
    depth_to_beam_points,
)
from streetloc.imaging.frames import image_specs


def recorded_frames(raw: Path, n: int) -> list[np.ndarray]:
    paths = sorted((raw / "depth").glob("*.png"))
    return [read_depth_png(p) for p in paths[:: max(1, len(paths) // n)][:n]]


def rendered_frames(params: Params, sensors: dict, n: int) -> list[np.ndarray]:
    """Depth images along a street of boxes (buildings, parked cars, a wall at its end), as
    the robot would record them driving down it with a slight weave."""
    import pybullet as pb

    from streetloc.config.conditions import CONDITIONS
    from streetloc.exact import exactmath
    from streetloc.sim.sensors import Camera

    client = pb.connect(pb.DIRECT)
    try:
        def box(center: tuple[float, float, float], half: tuple[float, float, float]) -> None:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.5, 0.4, 1],
                                       physicsClientId=client)
            pb.createMultiBody(0, col, vis, center, physicsClientId=client)

        rng = np.random.default_rng(0)
        box((25.0, 0.0, -0.05), (40.0, 20.0, 0.05))
        for x in np.arange(0.0, 60.0, 8.0):
            for side in (-1, 1):
                h = rng.uniform(3.0, 12.0)
                box((x, side * rng.uniform(8.0, 10.0), h / 2), (3.5, 1.5, h / 2))
                if rng.random() < 0.5:
                    box((x + 3.0, side * 4.0, 0.7), (2.0, 0.9, 0.7))
        box((62.0, 0.0, 4.0), (0.3, 12.0, 4.0))
        camera = Camera(params.camera)
        mount = np.asarray(sensors["camera"]["mount_xyz_base"])
        frames = []
        for x in np.linspace(0.0, 45.0, n):
            yaw = 0.15 * np.sin(x / 5.0)
            rot = np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler([0, 0, yaw]))).reshape(3, 3)
            eye = np.array([x, 0.0, sensors["base_height_m"]]) + exactmath.matmul(rot, mount)
            f = camera.render(client, eye, rot, CONDITIONS["clear"])
            depth = np.where(f.hit, f.depth_m, 0.0)
            depth[(depth < params.camera.depth_min_m) | (depth > params.camera.depth_max_m)] = 0.0
            frames.append(depth)
        return frames
    finally:
        pb.disconnect(physicsClientId=client)


def median_ms(fn: Callable[[np.ndarray], object], frames: list[np.ndarray], repeats: int = 3) -> float:
    """The median of ``repeats`` timed runs of every frame, in ms (the first run of a frame
    included: each frame is a fresh image to the function)."""
    runs = []
    for d in frames:
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn(d)
            runs.append(time.perf_counter() - t0)
    return statistics.median(runs) * 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--raw", default="data/raw/query")
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--tolerance-deg", type=float, default=0.3)
    args = ap.parse_args()
    params = load_params(args.params)
    raw = Path(args.raw)
    if list((raw / "depth").glob("*.png")) and (raw / "sensors.json").is_file():
        sensors = json.loads((raw / "sensors.json").read_text())
        frames, source = recorded_frames(raw, args.frames), f"recorded frames of {raw}"
    else:
        from streetloc.sim.recording import sensors_description

        sensors = sensors_description(params.simulation)
        frames = rendered_frames(params, sensors, args.frames)
        source = "frames rendered along a street of boxes"
    s = image_specs(params.images, sensors)
    view = replace(s.raster, forward=s.axes == "heading")
    max_range, tol = sensors["lidar"]["max_range_m"], args.tolerance_deg
    returns = [len(depth_to_beam_points(d, s.camera, s.beams, max_range, tol)) for d in frames]
    frames = [d for d, n in zip(frames, returns) if n]  # a frame without a return has no image

    cases = {
        "depth -> points on the LiDAR's beams":
            lambda d: depth_to_beam_points(d, s.camera, s.beams, max_range, tol),
        f"depth -> beam-sampled 2.5D ({s.axes}, noise filter {'on' if s.noise.enabled else 'off'})":
            lambda d: beam_sampled_depth_to_25d_image(d, s.camera, s.axes, ground=s.ground, beams=s.beams,
                                                      noise=s.noise, raster=view, max_range_m=max_range,
                                                      tolerance_deg=tol),
        f"depth -> dense 2.5D (stride {s.depth_stride}), for comparison":
            lambda d: depth_to_25d_image(d, s.camera, s.axes, ground=s.ground, noise=s.noise, raster=view,
                                         stride=s.depth_stride),
    }
    h, w = frames[0].shape if frames else (0, 0)
    print(f"beam-sampled depth, one thread, median ms per {w}x{h} frame over {len(frames)} {source} "
          f"(tolerance {tol} deg, {statistics.mean(returns):.0f} returns per frame on average):")
    for name, fn in cases.items():
        print(f"  {name:<62s} {median_ms(fn, frames):7.2f} ms")
    print("  goal: depth -> points on the LiDAR's beams <= 3 ms")


if __name__ == "__main__":
    main()
