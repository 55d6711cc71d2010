"""Stage ``track_variant@<variant>``: one variant's drive tracked in every mode run again on it,
and its tracked metrics."""

import sys
from pathlib import Path

from streetloc.core.entry import exit_on_input_error, stage_variant, start_stage
from streetloc.pipeline.track_variant import run_track_variant_stage


def main() -> None:
    params = start_stage()
    name = stage_variant(params, sys.argv[1:])
    with exit_on_input_error():
        run_track_variant_stage(params, name, Path("data/raw"), Path("data/images"), Path("data/features"),
                                Path("reports/tracked"), Path("data/robustness") / name,
                                Path("reports/robustness_modes") / f"{name}.json",
                                Path("data/robustness_neighbours") / name,
                                Path("reports/robustness_tracked") / f"{name}.json")


if __name__ == "__main__":
    main()
