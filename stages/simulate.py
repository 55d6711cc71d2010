"""Stage ``simulate``: record the map and query drives in the pybullet city (or, with
``data.source: kitti``, read them from a recorded KITTI dataset)."""

from pathlib import Path

from streetloc.core.entry import exit_on_input_error, start_stage
from streetloc.pipeline.simulate import run_source_stage


def main() -> None:
    params = start_stage()
    with exit_on_input_error():
        run_source_stage(params.data, params.simulation, Path("data/raw"), Path("reports/simulate"),
                         Path("reports/simulate_metrics.json"), params.executor)


if __name__ == "__main__":
    main()
