"""Stage ``robustness@<variant>``: the query drive re-recorded under a condition or fault, localized."""

import sys
from pathlib import Path

from streetloc.io import InputError
from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit
from streetloc.robustness import run_robustness_variant


def main() -> None:
    params = load_params_or_exit("params.yaml")
    if len(sys.argv) != 2 or sys.argv[1] not in params.robustness.variants:
        print(f"usage: robustness.py VARIANT (one of robustness.variants: "
              f"{', '.join(params.robustness.variants)})", file=sys.stderr)
        raise SystemExit(2)
    setup_logging()
    name = sys.argv[1]
    try:
        run_robustness_variant(params, name, Path("data/raw"), Path("data/images"), Path("models"),
                               Path("data/features"), Path("data/robustness") / name,
                               Path("reports/robustness") / f"{name}.json")
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    main()
