"""render_mode="rgb_array": the top-down frames drawn in numpy, with no display and no X server.

The renderer on crafted placements (no SUMO: where a vehicle lands, its colour, its
heading), then real SUMO episodes with ``DISPLAY`` unset: the frames show the equipped
vehicles where the backend says they are, change from one decision to the next, and the
backends report the same placements.
"""

from __future__ import annotations

import numpy as np
import pytest

from saint_torchrl import Scenario, SumoHighwayEnv
from saint_torchrl.environment.render_modes import available_render_modes
from saint_torchrl.environment.rendering import (
    BACKGROUND_COLOR,
    HUMAN_COLOR,
    ROAD_COLOR,
    TopDownRenderer,
    check_render_region,
    check_render_size,
)
from saint_torchrl.environment.sumo import EQUIPPED_COLOR, VehiclePlacements
from saint_torchrl.environment.sumo.native import native_built

RED = np.array(EQUIPPED_COLOR[:3])


@pytest.fixture
def no_display(monkeypatch, tmp_path):
    """No $DISPLAY and no Xvfb on PATH, as on a bare server (SUMO's binaries come from its wheel)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))


def pixels_of(frame: np.ndarray, color) -> np.ndarray:
    """(row, column) of every pixel of exactly ``color``."""
    return np.argwhere((frame == np.asarray(color, np.uint8)).all(-1))


def test_the_road_is_drawn_where_its_lanes_are_and_a_vehicle_where_it_stands():
    network = Scenario.load("onramp").network
    renderer = TopDownRenderer(network, size=(1280, 720))
    frame = renderer.draw(VehiclePlacements.empty())
    assert frame.shape == renderer.shape == (90, 1280, 3) and frame.dtype == np.uint8
    assert renderer.width % 2 == 0 and renderer.height % 2 == 0  # what video encoders need
    column, row = renderer.to_pixels(np.array([300.0]), np.array([-4.8]))  # the middle lane of the mainline
    assert (frame[int(row[0]), int(column[0])] == ROAD_COLOR).all()
    column, row = renderer.to_pixels(np.array([300.0]), np.array([-60.0]))  # between the mainline and the ramp
    assert (frame[int(row[0]), int(column[0])] == BACKGROUND_COLOR).all()
    # an equipped car heading east with its front at x = 500 m, a human one heading west at x = 1000 m
    cars = VehiclePlacements.from_rows(
        [("acc_4.55", 500.0, -4.8, 90.0, 4.55), ("human_4.55", 1000.0, -8.0, 270.0, 4.55)], {"acc_4.55"}
    )
    drawn = renderer.draw(cars)
    red, yellow = pixels_of(drawn, RED), pixels_of(drawn, HUMAN_COLOR)
    assert len(red) >= 4 and len(yellow) >= 4
    (front_column,), (lane_row,) = renderer.to_pixels(np.array([500.0]), np.array([-4.8]))
    assert abs(red[:, 0].mean() - lane_row) <= 1.0
    # the car lies behind its front bumper (west of it: it heads east), a car length long at most
    assert red[:, 1].max() <= front_column + 1 and red[:, 1].min() >= front_column - 4.55 * renderer.scale - 2
    (human_front,), _ = renderer.to_pixels(np.array([1000.0]), np.array([-8.0]))
    assert yellow[:, 1].min() >= human_front - 1  # heading west: it lies east of its front
    assert np.array_equal(renderer.draw(VehiclePlacements.empty()), frame)  # drawing leaves the road as it was


def test_a_region_draws_part_of_the_network_larger_and_bad_sizes_are_named():
    network = Scenario.load("onramp").network
    whole = TopDownRenderer(network)
    merge = TopDownRenderer(network, size=(800, 600), region=(600.0, -40.0, 1000.0, 10.0))
    assert merge.scale > 2 * whole.scale and merge.shape == (100, 800, 3)
    roundabout = TopDownRenderer(Scenario.load("roundabout").network)
    assert roundabout.shape == (720, 720, 3)
    for size in [(10, 720), (1280,), (1280.0, 720), (True, 720), (9000, 100)]:
        with pytest.raises(ValueError, match=r"render_size must be \(width, height\), two whole numbers"):
            check_render_size(size)
    for region in [(0, 0, 0, 1), (0, 0, 1), ("a", 0, 1, 1), (0, 0, float("inf"), 1)]:
        with pytest.raises(ValueError, match=r"render_region must be \(x_min, y_min, x_max, y_max\)"):
            check_render_region(region)


def test_the_network_gives_every_lanes_shape_and_width():
    network = Scenario.load("onramp").network
    assert network.lane_shape["main_in_0"] == ((0.0, -8.0), (700.0, -8.0))
    assert set(network.lane_edge) <= set(network.lane_shape) and set(network.internal_length) <= set(network.lane_shape)
    assert all(width == 3.2 for width in network.lane_width.values())


def test_rgb_array_frames_show_the_equipped_vehicles_where_sumo_has_them(no_display):
    assert available_render_modes() == ["rgb_array"]
    env = SumoHighwayEnv("onramp", render_mode="rgb_array", penetration_rate=0.5, seed=3, episode_length=120.0)
    try:
        road = env.render()  # before any SUMO: the road alone
        assert road.shape == (90, 1280, 3) and road.dtype == np.uint8 and not len(pixels_of(road, RED))
        td = env.reset()
        frames = []
        for _ in range(20):
            td["acc", "action"], td["ttc", "action"] = np.int64(9), np.int64(8)
            td = env.step(td)["next"]
            frames.append(env.render())
        placements = env.simulation.vehicle_placements()
        assert placements.equipped.sum() >= 3 and (~placements.equipped).sum() >= 3
        red = pixels_of(frames[-1], RED)
        renderer = env._view.renderer
        columns, rows = renderer.to_pixels(placements.x[placements.equipped], placements.y[placements.equipped])
        # every equipped front bumper has red pixels within a car length; every red pixel is near an equipped car
        for column, row in zip(columns, rows):
            if 0 <= column < renderer.width and 0 <= row < renderer.height:
                assert (np.hypot(red[:, 0] - row, red[:, 1] - column) <= 5).any()
        nearest = np.hypot(red[:, None, 0] - rows[None], red[:, None, 1] - columns[None]).min(1)
        assert (nearest <= 6).all()
        assert len(pixels_of(frames[-1], HUMAN_COLOR)) > 0
        assert not np.array_equal(frames[-2], frames[-1])  # the traffic moved between decisions
    finally:
        env.close()


@pytest.mark.skipif(not native_built(), reason="the native backend is not built (no C++ compiler at install)")
def test_the_backends_report_the_same_placements():
    placements = []
    for backend in ("native", "libsumo"):
        env = SumoHighwayEnv("roundabout", backend=backend, penetration_rate=0.5, seed=4, episode_length=60.0)
        try:
            td = env.reset()
            for _ in range(40):
                td["acc", "action"], td["ttc", "action"] = np.int64(9), np.int64(8)
                td = env.step(td)["next"]
            placements.append(env.simulation.vehicle_placements())
        finally:
            env.close()
    native, libsumo = placements
    assert len(native) > 5 and native.equipped.any()
    for field in ("x", "y", "angle", "length", "equipped"):
        assert np.array_equal(getattr(native, field), getattr(libsumo, field)), field


def test_bad_render_arguments_are_named_before_any_sumo():
    with pytest.raises(ValueError, match=r"render_mode='human' runs sumo-gui, which needs backend='traci'"):
        SumoHighwayEnv("onramp", render_mode="human", backend="libsumo")
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \('rgb_array', 'human'"):
        SumoHighwayEnv("onramp", render_mode="rgb")
    with pytest.raises(ValueError, match="render_size must be"):
        SumoHighwayEnv("onramp", render_mode="rgb_array", render_size=(0, 0))
    with pytest.raises(ValueError, match="render_region must be"):
        SumoHighwayEnv("onramp", render_mode="rgb_array", render_region=(1.0, 0.0, 0.0, 1.0))
