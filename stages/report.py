"""Stage ``report``: reports/report.md with the paper-style tables, figures and params."""

import sys
from pathlib import Path

from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit
from streetloc.report import run_report_stage


def main() -> None:
    load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_report_stage(Path("reports/metrics.json"), Path("reports/per_street.csv"), Path("params.yaml"),
                         Path("reports/robustness.json"), Path("reports/benchmarks/knn_scaling.csv"),
                         Path("reports/report.md"))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
