"""Stage ``report``: reports/report.md with the paper-style tables, figures and params."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.report import run_report_stage


def main() -> None:
    start_stage()
    with exit_on_input_error():
        run_report_stage(Path("reports/metrics.json"), Path("reports/per_street.csv"), Path("params.yaml"),
                         Path("reports/robustness.json"), Path("reports/benchmarks/knn_scaling.csv"),
                         Path("reports/report.md"))


if __name__ == "__main__":
    main()
