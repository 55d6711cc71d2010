"""Stage ``localize_variant@<variant>``: one variant's recording matched one frame at a time in
every mode against the clear map (the matches ``robustness_summary`` votes over), and the nearest
views its tracking reads."""

import sys
from pathlib import Path

from streetloc.core.entry import exit_on_input_error, stage_variant, start_stage
from streetloc.pipeline.localize_variant import run_localize_variant_stage


def main() -> None:
    params = start_stage()
    name = stage_variant(params, sys.argv[1:])
    with exit_on_input_error():
        run_localize_variant_stage(params, name, Path("data/raw"), Path("data/images"), Path("models"),
                                   Path("data/features"), Path("data/robustness") / name,
                                   Path("reports/robustness_modes") / f"{name}.json",
                                   Path("data/robustness_neighbours") / name,
                                   Path("data/robustness_matches") / name)


if __name__ == "__main__":
    main()
