"""Stage ``record_variant@<variant>``: the query drive under one condition (re-recorded) or sensor
fault (the clear recording faulted) of ``robustness.variants``, and its images."""

import sys
from pathlib import Path

from streetloc.core.entry import exit_on_input_error, stage_variant, start_stage
from streetloc.pipeline.record_variant import run_record_variant_stage


def main() -> None:
    params = start_stage()
    name = stage_variant(params, sys.argv[1:])
    with exit_on_input_error():
        run_record_variant_stage(params, name, Path("data/raw"), Path("data/robustness") / name,
                                 Path("reports/robustness_modes") / f"{name}.json")


if __name__ == "__main__":
    main()
