"""What the city-size study's own stages (``stages/scale_*.py``) do on start: ``scale/params.yaml``
validated (a bad file: one line naming the key, exit code 2, nothing written) and the city a
per-city stage runs named by its one argument."""

from __future__ import annotations

import sys
from pathlib import Path

from streetloc.config.params import ParamsError
from streetloc.core.logs import setup_logging
from streetloc.scale.config import ScaleParams, load_scale_params


def start_scale_stage(argv: list[str], city_stage: bool = True,
                      params_path: str | Path = "params.yaml") -> tuple[ScaleParams, str | None]:
    """The validated study params and, for a per-city stage, its city (one of ``cities``)."""
    try:
        p = load_scale_params(params_path)
        if city_stage and (len(argv) != 1 or argv[0] not in p.cities):
            got = " ".join(argv) if argv else "no city"
            raise ParamsError(f"cities: got {got!r} as the stage's city; allowed: one of "
                              f"{', '.join(p.cities)}")
    except ParamsError as exc:
        print(f"params error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    setup_logging()
    return p, (argv[0] if city_stage else None)
