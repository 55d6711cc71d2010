"""The street corridor streamed into pybullet as the robot drives: what is loaded, what the
sensors see, and how many bodies a long street keeps."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from streetloc.config.conditions import CONDITIONS
from streetloc.config.params import Params
from streetloc.sim.drive import SimContext, capture_frame, drive_street
from streetloc.sim.world import (
    CELL_M,
    FacadeTextures,
    StreetCorridor,
    _along_reach,
    facade_texture,
    generate_city,
    parts_near,
)

REACH_M, SLACK_M = 101.0, 0.7  # the default sensors' reach and offset


def city_params(smoke: Params, size_m: float, streets: int, **camera) -> Params:
    """The smoke config on a bigger city (streets along x first), small facade textures."""
    world = smoke.world.model_copy(update={"size_m": size_m, "streets": streets, "streets_x": streets // 2,
                                           "texture_px": 16})
    return smoke.model_copy(update={"world": world, "camera": smoke.camera.model_copy(update=camera)})


def test_facades_made_on_access_equal_those_made_at_once():
    eager, lazy = np.random.default_rng(5), np.random.default_rng(5)
    textures = FacadeTextures()
    image = facade_texture(eager, (0.6, 0.4, 0.3), 4, 5, 2, 32)
    index = textures.add(lazy, (0.6, 0.4, 0.3), 4, 5, 2, 32)
    # The layout drawn after a facade is the same whether its image is made or not.
    assert eager.random() == lazy.random()
    assert np.array_equal(textures[index], image) and np.array_equal(textures[index], image)


def test_loaded_segments_cover_the_sensors_reach_and_drop_what_is_behind(smoke_params, client, tmp_path):
    layout = generate_city(city_params(smoke_params, 400.0, 8).world)
    street = layout.streets[0]
    corridor_parts = parts_near(layout, street, 80.0)
    corridor = StreetCorridor(client, layout, street, corridor_parts, tmp_path, REACH_M, SLACK_M)
    along, _, reach = _along_reach(corridor_parts, street)
    for s in (1.0, 19.99, 20.0, 117.3, 250.0, 399.0, 150.0):
        corridor.advance(s)
        loaded = {id(p) for p in corridor.loaded_parts()}
        # Every part a sensor within SLACK_M of the robot could reach is there ...
        gap = np.abs(along - s) - reach
        assert all(id(p) in loaded for p, g in zip(corridor_parts, gap) if g <= REACH_M + SLACK_M)
        # ... and none whose segment lies wholly out of reach of the robot's cell.
        far_behind = along < s - 2 * CELL_M - SLACK_M - REACH_M - reach.max()
        far_ahead = along > s + 2 * CELL_M + SLACK_M + REACH_M + reach.max()
        assert not any(id(p) in loaded for p, f in zip(corridor_parts, far_behind | far_ahead) if f)
        assert pb.getNumBodies(physicsClientId=client) == 1 + corridor.body_count  # 1: the plane
    assert 0 < corridor.peak_bodies


@pytest.mark.parametrize("shadows", [False, True])
def test_streamed_frames_equal_those_with_the_whole_corridor_loaded(smoke_params, tmp_path, shadows):
    params = city_params(smoke_params, 400.0, 8, shadows=shadows)
    for sub in ("streamed", "whole"):
        (tmp_path / sub).mkdir()
    streamed = SimContext.create(params, tmp_path / "streamed", 1)
    whole = SimContext.create(params, tmp_path / "whole", 1)
    try:
        whole.corridor.reach_m = math.inf  # unbounded reach: every segment, the whole corridor
        whole.corridor.advance(0.0)
        street = streamed.streets[0]
        for s in (3.0, 96.5, 181.0, 275.2, 397.0):
            streamed.corridor.advance(s)
            assert streamed.corridor.body_count < whole.corridor.body_count
            (x, y), = street.to_world([s], [0.4])
            for ctx in (streamed, whole):
                ctx.robot.place(float(x), float(y), street.heading + 0.15)
            for cond in (CONDITIONS["clear"], CONDITIONS["dusk"]):
                a = capture_frame(streamed, cond, np.random.default_rng(3))
                b = capture_frame(whole, cond, np.random.default_rng(3))
                assert np.array_equal(a.rgb, b.rgb)
                assert np.array_equal(a.depth_m, b.depth_m)
                assert np.array_equal(a.points, b.points)
    finally:
        streamed.close()
        whole.close()


def test_bodies_stay_bounded_along_a_longer_street(smoke_params, tmp_path):
    peaks, corridors = [], []
    for size, streets in ((400.0, 8), (800.0, 16)):
        layout = generate_city(city_params(smoke_params, size, streets).world)
        street = layout.streets[0]
        cid = pb.connect(pb.DIRECT)
        try:
            corridor = StreetCorridor(cid, layout, street, parts_near(layout, street, 80.0),
                                      tmp_path / str(size), REACH_M, SLACK_M)
            for s in np.arange(1.0, street.length - 1.0, 0.5):
                corridor.advance(float(s))
            peaks.append(corridor.peak_bodies)
            corridors.append(len(corridor.segment_ids))
            # Every facade texture was loaded once, however often its segment came back.
            assert len(corridor.texture_ids) == len({p.texture for p in corridor._parts if p.texture >= 0})
        finally:
            pb.disconnect(physicsClientId=cid)
    assert corridors[1] > 1.8 * corridors[0]
    assert peaks[1] <= 1.25 * peaks[0]


def test_a_drive_streams_its_corridor_without_collisions(smoke_params, tmp_path):
    """A real drive on a street longer than the sensors' window: the bodies behind are
    removed, the frames are recorded and nothing is hit."""
    params = city_params(smoke_params, 160.0, 2, far_m=20.0)
    drive_map = params.drives.map.model_copy(update={"spacing_m": 8.0})
    params = params.model_copy(update={"lidar": params.lidar.model_copy(update={"max_range_m": 15.0}),
                                       "drives": params.drives.model_copy(update={"map": drive_map})})
    res = drive_street(params, "map", 1, tmp_path)
    assert res.collisions == 0
    assert res.s_covered[1] - res.s_covered[0] > 150.0
    assert len(res.frames) == len(list((tmp_path / "rgb").iterdir())) > 15
