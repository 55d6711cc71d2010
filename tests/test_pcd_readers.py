"""Recorded scans in the layout every reader expects: x y z intensity, float32 (PCL's
``PointXYZI``), read alike by Open3D's legacy and tensor readers and by a plain reader that
follows the header alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from streetloc.core.io import read_pcd_with_intensity, write_pcd
from streetloc.sim.drive import drive_street

_NUMPY_TYPES = {("F", "4"): "<f4", ("F", "8"): "<f8", ("U", "1"): "u1", ("U", "2"): "<u2", ("U", "4"): "<u4",
                ("I", "1"): "i1", ("I", "2"): "<i2", ("I", "4"): "<i4"}


def header_driven_read(path: Path) -> dict[str, np.ndarray]:
    """A binary PCD read from what its header says (FIELDS, SIZE, TYPE, COUNT, POINTS), as a
    reader with no knowledge of who wrote it does: each field as its own column."""
    raw = path.read_bytes()
    header: dict[str, list[str]] = {}
    offset = 0
    while True:
        end = raw.index(b"\n", offset)
        words = raw[offset:end].decode("ascii").split()
        offset = end + 1
        if words and not words[0].startswith("#"):
            header[words[0]] = words[1:]
        if words and words[0] == "DATA":
            break
    assert header["DATA"] == ["binary"]
    columns = zip(header["FIELDS"], header["SIZE"], header["TYPE"], header["COUNT"])
    dtype = np.dtype([(name, _NUMPY_TYPES[(t, s)], (int(c),) if int(c) > 1 else ())
                      for name, s, t, c in columns])
    rows = np.frombuffer(raw, dtype, count=int(header["POINTS"][0]), offset=offset)
    return {name: rows[name] for name in header["FIELDS"]}


@pytest.fixture(scope="module")
def recorded_scan(smoke_params, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("drive")
    drive_street(smoke_params.simulation, "map", 1, out)
    return sorted((out / "lidar").iterdir())[3]


def test_a_recorded_scan_is_float32_x_y_z_intensity(recorded_scan: Path):
    head = recorded_scan.read_bytes()[:300].decode("ascii", "replace")
    assert "FIELDS x y z intensity\n" in head and "SIZE 4 4 4 4\n" in head and "TYPE F F F F\n" in head


def test_every_reader_gives_the_recorded_points(recorded_scan: Path):
    import open3d as o3d

    points, intensity = read_pcd_with_intensity(recorded_scan)
    assert len(points) > 100 and np.abs(points).max() > 1.0
    np.testing.assert_array_equal(points, points.astype(np.float32))  # what the file holds, nothing finer

    legacy = np.asarray(o3d.io.read_point_cloud(str(recorded_scan)).points)
    np.testing.assert_array_equal(legacy, points)

    tensor = o3d.t.io.read_point_cloud(str(recorded_scan))
    np.testing.assert_array_equal(tensor.point.positions.numpy(), points.astype(np.float32))
    np.testing.assert_array_equal(tensor.point.intensity.numpy().reshape(-1), intensity)

    plain = header_driven_read(recorded_scan)
    np.testing.assert_array_equal(np.column_stack([plain["x"], plain["y"], plain["z"]]), points)
    np.testing.assert_array_equal(plain["intensity"], intensity)


def test_an_empty_scan_has_the_same_header_and_reads_as_no_points(tmp_path: Path):
    path = tmp_path / "empty.pcd"
    write_pcd(path, np.empty((0, 3)), np.empty(0, np.float32))
    assert "SIZE 4 4 4 4\n" in path.read_text()
    points, intensity = read_pcd_with_intensity(path)
    assert points.shape == (0, 3) and intensity.shape == (0,)
    assert all(len(v) == 0 for v in header_driven_read(path).values())
