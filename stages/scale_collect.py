"""Stage ``collect@<city>`` of ``scale/dvc.yaml``: the city's figures from its pipeline's
outputs (run in ``scale/``)."""

import sys
from pathlib import Path

from streetloc.config.params import load_params_or_exit
from streetloc.core.entry import exit_on_input_error
from streetloc.scale.collect import run_collect_stage
from streetloc.scale.entry import start_scale_stage


def main() -> None:
    _, city = start_scale_stage(sys.argv[1:])
    city_dir = Path("cities") / city
    params = load_params_or_exit(city_dir / "params.yaml")
    with exit_on_input_error():
        run_collect_stage(city, params, city_dir, Path("results") / "cities" / f"{city}.json")


if __name__ == "__main__":
    main()
