"""Benchmark of the simulation as the city grows (prints figures; not a test).

For cities from the paper's 100 m × 100 m (2 × 2 streets) up to 1 km × 1 km
(10 × 10 streets), each in a fresh process: the time to generate the layout,
the parts in a street's sensor corridor against the city's, the most corridor
bodies loaded at once as the drive streams it, and the wall time, frames and
peak memory (RSS) of recording the map drive of street 1 with one worker; then
the wall time per metre driven, whose constancy is the goal (simulate grows
linearly with street length), the time per frame of the longest street against
the shortest's in the same run, and the peak memory, which should not grow with
the number of streets.

    python benchmarks/bench_scale.py [--grids 100:2x2 200:2x2 400:4x4 1000:10x10]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys

CHILD = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
from streetloc.sim.drive import drive_street
from streetloc.config.params import load_params
from streetloc.sim.world import generate_city, parts_near
size, nx, ny = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
p = load_params("params.yaml")
world = p.world.model_copy(update={"size_m": size, "streets": nx + ny, "streets_x": nx})
p = p.model_copy(update={"world": world, "sim": p.sim.model_copy(update={"max_time_per_street_s": 10000.0})})
t0 = time.perf_counter()
city = generate_city(p.world)
gen_s = time.perf_counter() - t0
n_parts = len(city.parts)
near = parts_near(city, city.streets[0], max(p.lidar.max_range_m, p.camera.far_m))
del city
with tempfile.TemporaryDirectory() as out:
    res = drive_street(p, "map", 1, Path(out))
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"size_m": size, "grid": f"{nx}x{ny}", "parts": n_parts, "parts_built": len(near),
                  "peak_bodies": res.peak_bodies,
                  "generate_s": gen_s, "frames": len(res.frames), "street_m": res.metres,
                  "drive_s": res.wall_s, "peak_rss_mib": rss}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grids", nargs="+", default=["100:2x2", "200:2x2", "400:4x4", "1000:10x10"])
    args = ap.parse_args()
    print(f"{'city':>8s} {'grid':>6s} {'parts':>7s} {'corridor':>8s} {'bodies':>6s} {'gen s':>6s} "
          f"{'frames':>7s} {'drive s':>8s} {'ms/m':>7s} {'ms/frame':>9s} {'peak MiB':>9s}")
    rows = []
    for g in args.grids:
        size, grid = g.split(":")
        nx, ny = grid.split("x")
        out = subprocess.run([sys.executable, "-c", CHILD, size, nx, ny], capture_output=True, text=True,
                             check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        rows.append(r)
        print(f"{r['size_m']:>7.0f}m {r['grid']:>6s} {r['parts']:>7d} {r['parts_built']:>8d} "
              f"{r['peak_bodies']:>6d} {r['generate_s']:>6.1f} {r['frames']:>7d} {r['drive_s']:>8.1f} "
              f"{1000 * r['drive_s'] / r['street_m']:>7.0f} {1000 * r['drive_s'] / r['frames']:>9.0f} "
              f"{r['peak_rss_mib']:>9.0f}", flush=True)
    per_m = [r["drive_s"] / r["street_m"] for r in rows]
    print(f"drive time per metre: {min(per_m) * 1000:.0f}–{max(per_m) * 1000:.0f} ms/m "
          f"(ratio max/min {max(per_m) / min(per_m):.2f}; goal: linear in street length, ratio near 1)")
    # Other load on the machine only slows a run down: the fastest run of a size is its best estimate
    # (name a size twice in --grids, e.g. first and last, to measure it on both sides of the others).
    per_frame: dict[float, float] = {}
    for r in rows:
        per_frame[r["size_m"]] = min(per_frame.get(r["size_m"], math.inf), r["drive_s"] / r["frames"])
    short, long = min(per_frame), max(per_frame)
    print(f"time per frame, {long:.0f} m street against {short:.0f} m: "
          f"{per_frame[long] / per_frame[short]:.2f} (goal: within 1.10)")
    rss = [r["peak_rss_mib"] for r in rows]
    print(f"peak memory: {min(rss):.0f}–{max(rss):.0f} MiB (ratio max/min {max(rss) / min(rss):.2f})")


if __name__ == "__main__":
    main()
