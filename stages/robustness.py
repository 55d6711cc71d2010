"""Stage ``robustness``: the query drive under each condition (re-recorded) or sensor fault (the
clear recording faulted) of ``robustness.variants``, localized against the clear map."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.robustness import run_robustness_sweep


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_robustness_sweep(params, Path("data/raw"), Path("data/images"), Path("models"),
                             Path("data/features"), Path("reports/queries"), Path("reports/tracked"),
                             Path("data/robustness"),
                             Path("reports/robustness"))


if __name__ == "__main__":
    main()
