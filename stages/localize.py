"""Stage ``localize``: CNN features + K-NN for every mode and protocol."""

import sys
from pathlib import Path

from streetloc.io import InputError
from streetloc.localize import run_localize_stage
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    try:
        run_localize_stage(params.localize, params.train, Path("data/raw"), Path("data/images"),
                           Path("models"), Path("reports/queries"), Path("reports/trajectories"),
                           Path("data/features"))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
