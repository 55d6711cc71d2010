"""Peak memory and time of the ``lidar`` mode's localization with ``localize.low_memory`` off
and on (prints figures; not a test).

On a city of the city-size study (``scale/dvc.yaml``; ``dvc checkout`` brings its ``data/raw``,
``data/images`` and ``models``), each configuration in its own child process, taken in
turn ``--repeats`` times: ``localize.localize_all`` for ``lidar`` (the CNN features of the
database's views and of the queries, the PCA, the brute-force search), and the process's
peak RSS (``ru_maxrss``) and wall time, medians. The outputs are the same in both
configurations (only where freed memory goes differs); the digest of the per-query table
shows it.

    python benchmarks/bench_memory.py --work scale/cities/streets10 [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RUN = r"""
import hashlib, json, resource, sys, time
from pathlib import Path
import yaml
from streetloc.core.protocols import DriveFrames
from streetloc.cnn.network import set_deterministic
from streetloc.place.localizer import localize_all
from streetloc.config.params import params_from_dict
from streetloc.core.protocols import protocol_frames
from streetloc.cnn.training import read_index
work, low = Path(sys.argv[1]), sys.argv[2] == "on"
p = params_from_dict(yaml.safe_load((work / "params.yaml").read_text()))
set_deterministic(p.train.seed, p.train.threads)
lp = p.localize.model_copy(update={"low_memory": low})
raw, images = work / "data" / "raw", work / "data" / "images"
map_index, query_index = read_index(images, "map"), read_index(images, "query")
tp = p.train
db, db_drive, queries, q_drive = protocol_frames("drives", map_index, query_index, tp.split_train_fraction,
                                                 tp.split_seed)
sensors = json.loads((raw / "map" / "sensors.json").read_text())
t = time.perf_counter()
table = localize_all(DriveFrames(db, raw / db_drive, images / db_drive),
                     DriveFrames(queries, raw / q_drive, images / q_drive), work / "models", "drives",
                     lp, sensors, modes=("lidar",))["lidar"]
wall = time.perf_counter() - t
digest = hashlib.sha256(table.to_csv(index=False).encode()).hexdigest()[:12]
print(json.dumps({"wall_s": wall, "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rows": len(db), "queries": len(queries), "table": digest}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", type=Path, required=True,
                    help="a city of the study, e.g. scale/cities/streets10")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    runs: dict[str, list[dict]] = {"off": [], "on": []}
    for _ in range(args.repeats):
        for c in runs:
            out = subprocess.run([sys.executable, "-c", RUN, str(args.work), c], capture_output=True,
                                 text=True, check=True, cwd=ROOT)
            runs[c].append(json.loads(out.stdout.strip().splitlines()[-1]))
    first = runs["off"][0]
    print(f"lidar localization, {first['rows']} map frames, {first['queries']} queries "
          f"(median of {args.repeats}, in turn):")
    base = statistics.median(r["wall_s"] for r in runs["off"])
    for c, rs in runs.items():
        wall = statistics.median(r["wall_s"] for r in rs)
        peak = statistics.median(r["peak_mib"] for r in rs)
        print(f"  low_memory {c:3s}: {wall:6.1f} s ({wall / base:.2f}×), peak RSS {peak:6.0f} MiB, "
              f"table {rs[0]['table']}")


if __name__ == "__main__":
    main()
