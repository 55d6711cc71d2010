"""Stage ``evaluate``: the paper's metrics (eq. 9-12) and Recall@1 for every mode and protocol."""

import sys
from pathlib import Path

from streetloc.evaluate import run_evaluate_stage
from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_evaluate_stage(Path("reports/queries"), Path("reports/metrics.json"),
                           Path("reports/per_street.csv"), Path("reports/evaluate"), params.world)
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
