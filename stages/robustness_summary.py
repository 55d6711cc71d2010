"""Stage ``robustness_summary``: reports/robustness.json and its plots."""

import sys
from pathlib import Path

from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit
from streetloc.robustness import run_robustness_summary


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_robustness_summary(params.robustness.variants, Path("reports/metrics.json"),
                               Path("reports/robustness"), Path("reports/robustness.json"),
                               Path("reports/robustness_plots"))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
