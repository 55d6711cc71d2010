"""Stage ``evaluate``: the paper's metrics (eq. 9-12) and Recall@1 for every mode and protocol."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.evaluate import run_evaluate_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_evaluate_stage(Path("reports/queries"), Path("reports/tracked"), Path("reports/metrics.json"),
                           Path("reports/per_street.csv"), Path("reports/evaluate"), params.world,
                           Path("reports/headline.json"), params.data)


if __name__ == "__main__":
    main()
