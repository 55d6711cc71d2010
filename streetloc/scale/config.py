"""Typed schema of ``scale/params.yaml``, the city-size study's own params.

Each city is the pipeline's ``params.yaml`` (``base``) with its size, the study's frame
spacing and, with ``memory: lean``, the memory params of docs/scale_and_memory.md. A problem
raises :class:`~streetloc.config.params.ParamsError` with one line naming the dotted key, as
the pipeline's own params do.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from streetloc.config.params import ParamsError

CITY_NAME_CHARS = "abcdefghijklmnopqrstuvwxyz0123456789_"


class CitySpec(BaseModel):
    """One city: ``streets`` in a square of side ``size_m`` (``streets_x`` of them along x,
    0: half), built from ``seed`` (null: the base params' ``world.seed``). Their ranges are
    ``world``'s (streetloc/config/params.py), checked when the city's params are made."""

    model_config = ConfigDict(extra="forbid", strict=True)
    streets: int
    size_m: float = Field(strict=False)
    streets_x: int = 0
    seed: int | None = None


class ScaleParams(BaseModel):
    """``scale/params.yaml``."""

    model_config = ConfigDict(extra="forbid", strict=True)
    base: str = "../params.yaml"  # the pipeline params every city starts from (relative to scale/)
    spacing_m: float = Field(default=2.0, gt=0.0, le=10.0, strict=False)  # drives.{map,query}.spacing_m
    memory: Literal["lean", "base"] = "lean"
    cities: dict[str, CitySpec] = Field(min_length=1)


def _one_line(exc: ValidationError) -> str:
    err = exc.errors(include_url=False)[0]
    key = ".".join(str(p) for p in err["loc"])
    if err["type"] == "extra_forbidden":
        return f"{key}: unknown key (got {err['input']!r})"
    return f"{key}: got {err.get('input')!r}, {err['msg'].lower()}"


def scale_params_from_dict(data: dict | None) -> ScaleParams:
    """Validate a parsed ``scale/params.yaml``; raises :class:`ParamsError`."""
    try:
        p = ScaleParams.model_validate(data or {})
    except ValidationError as exc:
        raise ParamsError(_one_line(exc)) from None
    for name in p.cities:
        if not name or any(c not in CITY_NAME_CHARS for c in name):
            raise ParamsError(f"cities.{name}: a city's name is a directory name: lower-case letters, "
                              "digits and _")
    return p


def load_scale_params(path: str | Path) -> ScaleParams:
    """Read and validate ``scale/params.yaml``; raises :class:`ParamsError`."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    return scale_params_from_dict(data)
