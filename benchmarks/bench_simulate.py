"""Benchmark of the ``simulate`` stage (prints figures; not a test).

1. Recording overhead: one street is driven and recorded (physics, control,
   sensor noise, PNG/PCD writes), then the raw sensor calls alone
   (``rayTestBatch`` + ``getCameraImage`` with the same arguments) are timed
   for the same recorded poses in a fresh client. Reports frames per second
   of both, and our overhead over that floor; medians of ``--repeats`` runs.
2. Whole stage: ``simulate`` with ``sim.workers = 1`` and ``= 2`` side by side,
   with a check that both write byte-identical files.

    python benchmarks/bench_simulate.py [--params params.yaml] [--street 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import tempfile
import time
from pathlib import Path

import pybullet as pb

from streetloc.config.conditions import CONDITIONS
from streetloc.config.params import load_params
from streetloc.sensor_models.camera_condition import light_direction
from streetloc.sim.drive import SimContext, drive_street
from streetloc.sim.recording import simulate


def sensor_floor(params, frames: list[dict]) -> float:
    """Seconds spent in rayTestBatch + getCameraImage alone for the recorded poses."""
    with tempfile.TemporaryDirectory() as work:
        ctx = SimContext.create(params, Path(work))
        try:
            lp, cp = params.lidar, params.camera
            dirs = ctx.lidar.directions.reshape(-1, 3)
            cond = CONDITIONS[params.drives.map.condition]
            calls = []
            for f in frames:
                pb.resetBasePositionAndOrientation(ctx.robot.body, [f["x"], f["y"], f["z"]],
                                                   [f["qx"], f["qy"], f["qz"], f["qw"]],
                                                   physicsClientId=ctx.client)
                origin, rot = ctx.robot.sensor_pose(ctx.robot.geometry.lidar_offset)
                eye, _ = ctx.robot.sensor_pose(ctx.robot.geometry.camera_offset)
                world = dirs @ rot.T
                view = pb.computeViewMatrix(eye.tolist(), (eye + rot[:, 0]).tolist(), rot[:, 2].tolist())
                calls.append((f, origin + world * lp.min_range_m, origin + world * lp.max_range_m, view))
            t_total = 0.0
            for f, start, end, view in calls:
                pb.resetBasePositionAndOrientation(ctx.robot.body, [f["x"], f["y"], f["z"]],
                                                   [f["qx"], f["qy"], f["qz"], f["qw"]],
                                                   physicsClientId=ctx.client)
                t0 = time.perf_counter()
                pb.rayTestBatch(start, end, numThreads=lp.num_threads, physicsClientId=ctx.client)
                pb.getCameraImage(cp.width_px, cp.height_px, view, ctx.camera.projection,
                                  renderer=pb.ER_TINY_RENDERER, lightDirection=light_direction(cond),
                                  lightColor=list(cond.light_color), lightDistance=100.0,
                                  shadow=int(cp.shadows), lightAmbientCoeff=cond.ambient,
                                  lightDiffuseCoeff=cond.diffuse, lightSpecularCoeff=cond.specular,
                                  flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=ctx.client)
                t_total += time.perf_counter() - t0
            return t_total
        finally:
            ctx.close()


def tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--street", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-stage", action="store_true", help="only the recording-overhead part")
    args = ap.parse_args()
    params = load_params(args.params)

    rec_fps, floor_fps, ratios = [], [], []
    for i in range(args.repeats):
        with tempfile.TemporaryDirectory() as out:
            res = drive_street(params, "map", args.street, Path(out))
        floor = sensor_floor(params, res.frames)
        n = len(res.frames)
        rec_fps.append(n / res.wall_s)
        floor_fps.append(n / floor)
        ratios.append(res.wall_s / floor)
        print(f"  run {i + 1}: {n} frames, recorded {res.wall_s:.2f} s, sensor floor {floor:.2f} s")
    med = statistics.median
    print(f"recording, map drive street {args.street} ({args.repeats} runs, medians):")
    print(f"  recorded frames/s      {med(rec_fps):8.2f}")
    print(f"  sensor floor frames/s  {med(floor_fps):8.2f}   (rayTestBatch + getCameraImage alone)")
    print(f"  overhead over floor    {100 * (med(ratios) - 1):7.1f} %   (goal <= 25 %)")

    if args.skip_stage:
        return
    times, digests = {}, {}
    for workers in (1, 2):
        p = params.model_copy(update={"sim": params.sim.model_copy(update={"workers": workers})})
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            simulate(p, Path(out))
            times[workers] = time.perf_counter() - t0
            digests[workers] = tree_digest(Path(out))
    frames = "both drives"
    print(f"whole simulate ({frames}):")
    print(f"  workers=1 {times[1]:7.1f} s")
    print(f"  workers=2 {times[2]:7.1f} s   speed-up {times[1] / times[2]:.2f}x   (goal: < 120 s)")
    print(f"  outputs identical: {digests[1] == digests[2]}")


if __name__ == "__main__":
    main()
