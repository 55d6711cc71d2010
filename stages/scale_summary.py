"""Stage ``summary`` of ``scale/dvc.yaml``: the study's table, report and plot (run in
``scale/``)."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error
from streetloc.scale.entry import start_scale_stage
from streetloc.scale.summary import run_summary_stage


def main() -> None:
    start_scale_stage([], city_stage=False)
    with exit_on_input_error():
        run_summary_stage(Path("results") / "cities", Path("results") / "scale.json",
                          Path("results") / "scale.md", Path("results") / "scale.png")


if __name__ == "__main__":
    main()
