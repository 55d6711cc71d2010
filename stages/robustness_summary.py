"""Stage ``robustness_summary``: each variant's metrics voted with localize.k, reports/robustness.json and
its plots."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.robustness_summary import run_robustness_summary


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_robustness_summary(params.robustness.variants, params.localize.k, Path("reports/metrics.json"),
                               Path("reports/queries"), Path("data/robustness_matches"),
                               Path("reports/robustness_modes"), Path("reports/robustness"),
                               Path("reports/robustness_tracked"),
                               Path("reports/robustness.json"),
                               Path("reports/robustness_plots"), Path("reports/robustness_headline.json"))


if __name__ == "__main__":
    main()
