import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from streetloc.config.params import WorldParams
from streetloc.sim.world import build_city, generate_city, parts_near, street_grid


def _aabbs(params: WorldParams) -> list:
    cid = pb.connect(pb.DIRECT)
    try:
        bodies = build_city(cid, generate_city(params), Path(tempfile.mkdtemp()))
        ids = sorted(i for ids in bodies.values() for i in ids)
        return [np.round(pb.getAABB(i, physicsClientId=cid), 9).tolist() for i in ids[1:]]
    finally:
        pb.disconnect(physicsClientId=cid)


def test_same_seed_gives_the_identical_world():
    p = WorldParams(size_m=60.0)
    a, b = generate_city(p), generate_city(p)
    assert a.parts == b.parts
    assert all(np.array_equal(x, y) for x, y in zip(a.textures, b.textures))
    assert _aabbs(p) == _aabbs(p)


def test_another_seed_gives_another_city_with_the_same_structure():
    a, b = generate_city(WorldParams(seed=0)), generate_city(WorldParams(seed=3))
    assert a.streets == b.streets
    assert a.parts != b.parts
    cats = {"building", "tree_trunk", "car", "obstacle", "sidewalk"}
    assert cats <= {p.category for p in a.parts} and cats <= {p.category for p in b.parts}


def test_default_grid_is_four_named_streets_two_each_way():
    streets = street_grid(WorldParams())
    assert [s.axis for s in streets] == ["x", "x", "y", "y"]
    assert len({s.name for s in streets}) == 4
    assert all(s.length == 100.0 for s in streets)


def test_street_frame_round_trip():
    for st in street_grid(WorldParams()):
        xy = st.to_world(np.array([3.0, 50.0]), np.array([1.0, -2.0]))
        np.testing.assert_allclose(st.to_street(xy), [[3.0, 1.0], [50.0, -2.0]])


def test_roadway_stays_clear_of_the_drive_lines():
    """Obstacles and parked cars leave a corridor for the map and query lines."""
    p = WorldParams()
    city = generate_city(p)
    for st in city.streets:
        for part in city.parts:
            if part.category not in ("car", "obstacle"):
                continue
            s, e = st.to_street(np.array(part.position[:2]))
            half_across = part.size[0] if part.shape != "box" else (
                part.size[1] if st.axis == "x" else part.size[0])
            if abs(e) < p.road_width_m / 2 and 0 <= s <= st.length:
                # Robot half width ~0.36 m on lines at e = 0 and e = 1.
                assert e + half_across < -0.36 or e - half_across > 1.36


def test_streets_look_different():
    city = generate_city(WorldParams())
    assert len({c.palette for c in city.characters}) == len(city.streets)
    assert len({c.height_band for c in city.characters}) == len(city.streets)


def test_textures_follow_texture_size():
    city = generate_city(WorldParams(texture_px=32))
    assert city.textures and all(t.shape == (32, 32, 3) and t.dtype == np.uint8 for t in city.textures)


def test_n_by_m_grid_with_numbered_streets_beyond_the_named_ones():
    streets = street_grid(WorldParams(streets=12, streets_x=5, size_m=600.0))
    assert [s.axis for s in streets] == ["x"] * 5 + ["y"] * 7
    assert len({s.name for s in streets}) == 12 and streets[-1].name == "Street 12"
    assert all(s.length == 600.0 for s in streets)
    coords = [s.coord for s in streets if s.axis == "y"]
    np.testing.assert_allclose(np.diff(coords), 600.0 / 8)


def test_a_drive_builds_only_the_corridor_its_sensors_see():
    """In a big city a street's drive loads the parts near that street only; in the
    default city every part is within sight of every street."""
    big = generate_city(WorldParams(streets=8, size_m=400.0))
    st = big.streets[0]
    kept = parts_near(big, st, 30.0)
    assert 0 < len(kept) < len(big.parts) / 2
    kept_ids = {id(p) for p in kept}
    for part in big.parts:
        if id(part) not in kept_ids:
            assert abs(part.position[1] - st.coord) > 30.0  # street 1 runs along x
    small = generate_city(WorldParams())
    assert all(len(parts_near(small, s, 80.0)) == len(small.parts) for s in small.streets)
