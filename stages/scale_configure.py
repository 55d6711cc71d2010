"""Stage ``configure@<city>`` of ``scale/dvc.yaml``: the city's pipeline params, from the base
params and ``scale/params.yaml`` (run in ``scale/``)."""

import sys
from pathlib import Path

from streetloc.core.entry import exit_on_input_error
from streetloc.scale.cities import write_city_params
from streetloc.scale.entry import start_scale_stage


def main() -> None:
    p, city = start_scale_stage(sys.argv[1:])
    with exit_on_input_error():
        write_city_params(p, city, Path(p.base), Path("cities") / city / "params.yaml")


if __name__ == "__main__":
    main()
