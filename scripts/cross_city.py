"""One city's trained models localizing in another city, without retraining (prints JSON).

``--models`` is a pipeline checkout's ``models/`` (say, the default ``world.seed: 0``);
``--city`` another checkout after ``dvc repro localize`` with other world params (say,
``-S world.seed=1``): its map drive, query drive and images. Each mode's database index is
built afresh from the other city's map with the given models (nothing of the other city's
own models is read), the queries localized, and the metrics of each mode printed, with the
other city's own metrics (its ``reports/metrics.json``, its own models) beside them:

    python scripts/cross_city.py --models models --city ../seed1 [--modes lidar lidar_retrieval]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from streetloc.cnn.network import set_deterministic
from streetloc.config.params import load_params
from streetloc.core.protocols import DriveFrames
from streetloc.evaluation.tables import table_metrics
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import localize_all

KEYS = ("street_accuracy", "recall1_5m", "recall1_10m", "med_m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=Path, required=True, help="the trained city's models/")
    ap.add_argument("--city", type=Path, required=True, help="the other city's pipeline checkout")
    ap.add_argument("--modes", nargs="+",
                    default=["lidar", "lidar_icp", "lidar_retrieval", "lidar_retrieval_icp", "depth25d"])
    args = ap.parse_args()
    params = load_params(args.city / "params.yaml")
    set_deterministic(params.train.seed, params.train.threads)
    raw, images = args.city / "data" / "raw", args.city / "data" / "images"
    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    database = DriveFrames(read_index(images, "map"), raw / "map", images / "map")
    query = DriveFrames(read_index(images, "query"), raw / "query", images / "query")
    tables = localize_all(database, query, args.models, "drives", params.localize, sensors,
                          modes=tuple(args.modes))
    own_path = args.city / "reports" / "metrics.json"
    own = json.loads(own_path.read_text()).get("drives", {}) if own_path.is_file() else {}
    out = {}
    for mode in args.modes:
        m = table_metrics(tables[mode])
        out[mode] = {"other_city_models": {k: m[k] for k in KEYS if k in m},
                     "own_models": {k: own[mode][k] for k in KEYS if k in own.get(mode, {})}}
    json.dump(out, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
