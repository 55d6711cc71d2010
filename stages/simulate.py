"""Stage ``simulate``: record the map and query drives in the pybullet city."""

from pathlib import Path

from streetloc.logs import setup_logging
from streetloc.params import load_params_or_exit
from streetloc.simulate import run_simulate_stage


def main() -> None:
    params = load_params_or_exit("params.yaml")
    setup_logging()
    run_simulate_stage(params, Path("data/raw"), Path("reports/simulate"),
                       Path("reports/simulate_metrics.json"))


if __name__ == "__main__":
    main()
