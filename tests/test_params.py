import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from streetloc.config.params import Params, ParamsError, load_params, params_from_dict
from tests.conftest import ROOT, SMOKE_PARAMS, params_with


def test_committed_params_are_the_schema_defaults():
    assert load_params(ROOT / "params.yaml") == Params()


def test_smoke_params_are_complete_and_valid():
    data = yaml.safe_load(SMOKE_PARAMS.read_text())
    assert set(data) == set(yaml.safe_load((ROOT / "params.yaml").read_text()))
    assert load_params(SMOKE_PARAMS).world.streets == 2


@pytest.mark.parametrize("key,value,fragment", [
    ("world.streets", "four", "world.streets: got 'four', expected an integer"),
    ("world.streets", 1, "world.streets: got 1, allowed range [2, 40]"),
    ("drives.map.spacing_m", -0.5, "drives.map.spacing_m: got -0.5, allowed range (0.0"),
    ("drives.query.condition", "snow", "drives.query.condition: got 'snow', expected one of clear"),
    ("world.colour", 3, "world.colour: unknown key (got 3)"),
    ("lidar.elevation_deg", [15.0, -15.0], "lidar.elevation_deg: got [15.0, -15.0], expected increasing"),
    ("camera.shadows", "yes", "camera.shadows: got 'yes', expected true/false"),
])
def test_bad_values_name_the_key(key, value, fragment):
    with pytest.raises(ParamsError) as err:
        params_from_dict(params_with(key, value))
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_too_many_rays_per_batch_rejected():
    data = params_with("lidar.beams", 64)
    data["lidar"]["azimuth_steps"] = 256  # 16384 rays: pybullet returns nothing
    with pytest.raises(ParamsError, match="16383"):
        params_from_dict(data)


@pytest.mark.parametrize("key,value", [
    ("world.streets", "four"), ("drives.map.spacing_m", -1.0),
    ("drives.map.condition", "hail"), ("sim.unknown_key", 1),
])
def test_stage_rejects_bad_params_with_exit_2_and_writes_nothing(tmp_path: Path, key, value):
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params_with(key, value)))
    proc = subprocess.run([sys.executable, str(ROOT / "stages" / "simulate.py")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["params.yaml"]


def test_unreadable_params_file_is_named(tmp_path: Path):
    bad = tmp_path / "params.yaml"
    bad.write_text("world: [unclosed")
    with pytest.raises(ParamsError, match="params.yaml: not valid YAML"):
        load_params(bad)
