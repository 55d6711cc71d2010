"""Stage ``robustness@<variant>``: the query drive under a condition (re-recorded) or a sensor fault
(the clear recording faulted), localized against the clear map."""

import sys
from pathlib import Path

from streetloc.entry import exit_on_input_error, start_stage
from streetloc.robustness import run_robustness_variant


def main() -> None:
    params = start_stage()
    if len(sys.argv) != 2 or sys.argv[1] not in params.robustness.variants:
        print(f"usage: robustness.py VARIANT (one of robustness.variants: "
              f"{', '.join(params.robustness.variants)})", file=sys.stderr)
        raise SystemExit(2)
    name = sys.argv[1]
    with exit_on_input_error():
        run_robustness_variant(params, name, Path("data/raw"), Path("data/images"), Path("models"),
                               Path("data/features"), Path("reports/queries"), Path("data/robustness") / name,
                               Path("reports/robustness") / f"{name}.json")


if __name__ == "__main__":
    main()
