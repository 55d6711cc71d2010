"""Each city's pipeline params: the base ``params.yaml`` with the city's size (stage
``configure@<city>`` of ``scale/dvc.yaml``)."""

from __future__ import annotations

import copy
import logging
import math
from pathlib import Path

import yaml

from streetloc.config.params import ParamsError, load_params, params_from_dict, params_to_dict
from streetloc.core.io import atomic_write_text
from streetloc.scale.config import CitySpec, ScaleParams

log = logging.getLogger(__name__)

# memory: lean — the memory params of docs/scale_and_memory.md (the same CNN to float rounding,
# a smaller peak): training steps 8 images at a time from a scratch file, freed memory returned.
LEAN_MICRO_BATCH = 8
# sim.max_time_per_street_s: at least this many times a street's drive at cruise speed, so that
# a long street is driven to its end; never below the base params' value.
MAX_TIME_FACTOR = 4.0
MAX_TIME_CAP_S = 10000.0  # the params schema's upper bound


def city_params(base: dict, city: CitySpec, p: ScaleParams) -> dict:
    """The base params (a parsed ``params.yaml``) for ``city``: its streets, side and seed, both
    drives' frames every ``p.spacing_m``, the lean memory params if asked, and the time per
    street the city's street length needs. Raises :class:`ParamsError` for a base the study
    cannot use (a recorded source: a city is simulated)."""
    d = params_to_dict(params_from_dict(copy.deepcopy(base)))  # every key spelt out
    if d["data"]["source"] != "simulate":
        raise ParamsError(f"data.source: got {d['data']['source']!r} in the base params; the city-size "
                          "study simulates its cities: simulate")
    d["world"].update(streets=city.streets, streets_x=city.streets_x, size_m=float(city.size_m))
    if city.seed is not None:
        d["world"]["seed"] = city.seed
    for drive in ("map", "query"):
        d["drives"][drive]["spacing_m"] = float(p.spacing_m)
    if p.memory == "lean":
        d["train"].update(micro_batch=LEAN_MICRO_BATCH, stream_images=True)
        d["localize"]["low_memory"] = True
    cruise = d["controller"]["cruise_speed_mps"] * min(d["drives"]["map"]["speed_scale"],
                                                        d["drives"]["query"]["speed_scale"])
    needed = math.ceil(MAX_TIME_FACTOR * city.size_m / cruise)
    base_s = d["sim"]["max_time_per_street_s"]
    d["sim"]["max_time_per_street_s"] = float(min(MAX_TIME_CAP_S, max(base_s, needed)))
    return params_to_dict(params_from_dict(d))


def write_city_params(p: ScaleParams, name: str, base_path: Path, out_path: Path) -> None:
    """Stage ``configure@<name>``: the city's params file, validated, written atomically."""
    load_params(base_path)  # a bad base: its own one-line error
    city = p.cities[name]
    try:
        params = city_params(yaml.safe_load(base_path.read_text()), city, p)
    except ParamsError as exc:
        raise ParamsError(f"cities.{name} gives {exc}") from None
    header = (f"# City {name} of the city-size study: {city.streets} streets in {city.size_m:g} m x "
              f"{city.size_m:g} m. Written by scale/dvc.yaml's configure@{name} from {base_path.as_posix()} "
              "and scale/params.yaml; edit those, not this file.\n")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_path, header + yaml.safe_dump(params, sort_keys=False))
    log.info("city %s: %d streets, %.0f m, frames every %.1f m", name, city.streets, city.size_m, p.spacing_m)
