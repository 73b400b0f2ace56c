"""The visualisation modes on known geometry (tests/phosphene/scenes.py)."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import Frame, State
from navaid_plugins.phosphene import PhospheneConfig, PhospheneRenderer
from navaid_plugins.phosphene.floor_modes import ceiling_lines
from navaid_plugins.phosphene.scene_view import SceneView

from .scenes import BOX, INTRINSICS, WALL_Y, corridor_state


def floor_points(renderer: PhospheneRenderer, state: State):
    """Brute-force landing points of the phosphene rays on the floor z = 0 (absolute frame)."""
    T = state.world_from_camera
    d = renderer.modes.camera.rays_camera @ T[:3, :3].T
    t = -T[2, 3] / d[:, 2]
    pts = T[:3, 3] + t[:, None] * d
    return (t > 0), pts[:, :2]


def test_chess_floor_squares_follow_absolute_x_y():
    cfg = PhospheneConfig(mode="chess-floor", ceiling_lines=False)
    r = PhospheneRenderer(cfg)
    state = corridor_state(0.3)
    values = r.intensities(state)
    ahead, xy = floor_points(r, state)
    lit = values > 0
    assert lit.sum() > 300
    # every lit phosphene lands on the floor inside the polygon, with the square's colour
    assert np.all(ahead[lit])
    parity = (np.floor(xy[lit, 0] / 0.5) + np.floor(xy[lit, 1] / 0.5)) % 2 == 0
    np.testing.assert_array_equal(values[lit], np.where(parity, 1.0, 0.5))
    # nothing lit beyond the walls or in the box's shadow
    assert np.all(np.abs(xy[lit, 1]) <= WALL_Y + 1e-9)
    in_box = (xy[:, 0] > BOX[0, 0]) & (xy[:, 0] < BOX[1, 0]) & (xy[:, 1] > BOX[0, 1]) & (xy[:, 1] < BOX[2, 1])
    assert not np.any(lit & in_box & ahead)


def test_pattern_moves_with_the_camera():
    cfg = PhospheneConfig(mode="chess-floor", ceiling_lines=False)
    r = PhospheneRenderer(cfg)
    a = r.intensities(corridor_state(0.0))
    one_tile = r.intensities(corridor_state(0.5))
    two_tiles = r.intensities(corridor_state(1.0))
    both = (a > 0) & (one_tile > 0) & (two_tiles > 0)
    # the polygon moves too, so compare where all three see floor: white ↔ gray after one tile
    assert np.mean(a[both] != one_tile[both]) > 0.9
    assert np.mean(a[both] == two_tiles[both]) > 0.9


def test_ceiling_lines_converge_to_the_heading_vanishing_point():
    cfg = PhospheneConfig(mode="chess-floor", focal_px=200.0)
    r = PhospheneRenderer(cfg)
    for heading_deg in (0.0, 20.0):
        state = corridor_state(0.0, pitch_deg=0.0, heading=np.radians(heading_deg))
        view = SceneView(state, r.modes.camera)
        on = ceiling_lines(view, cfg)
        assert on.sum() > 20
        # the vanishing point of the heading in the virtual image (camera looks along +x)
        v = np.array([np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg)), 0.0])
        vc = state.world_from_camera[:3, :3].T @ v
        vp = vc[:2] / vc[2]
        norm = r.modes.camera.normalised[on]
        # lit phosphenes are above the horizon, on the two sides of the vanishing point, and their
        # lines extrapolate to it
        assert np.all(norm[:, 1] < 0)
        left, right = norm[norm[:, 0] < vp[0]], norm[norm[:, 0] > vp[0]]
        assert len(left) > 5 and len(right) > 5
        for side_pts in (left, right):
            slope, icpt = np.polyfit(side_pts[:, 0], side_pts[:, 1], 1)
            assert abs(slope * vp[0] + icpt - vp[1]) < 0.05


def test_single_level_draws_the_borders():
    r2 = PhospheneRenderer(PhospheneConfig(mode="chess-floor", levels=2, ceiling_lines=False))
    r3 = PhospheneRenderer(PhospheneConfig(mode="chess-floor", ceiling_lines=False))
    state = corridor_state(0.0)
    v2, v3 = r2.intensities(state), r3.intensities(state)
    assert set(np.unique(v2)) <= {0.0, 1.0}
    gray = v3 == 0.5
    border = gray & (v2 == 1.0)
    assert border.sum() > 10  # gray squares on the polygon's border are lit
    inner_gray = gray & (v2 == 0.0)
    assert inner_gray.sum() > 50  # gray squares inside are off
    nb = r2.map.neighbours()
    floor = v3 > 0
    assert np.all(~np.all(floor[nb[border]], axis=1))


def test_three_levels_are_black_gray_white():
    r = PhospheneRenderer(PhospheneConfig(mode="chess-floor"))
    assert set(np.unique(r.intensities(corridor_state(0.0)))) == {0.0, 0.5, 1.0}


@pytest.mark.parametrize("mode", ["grayscale", "depth", "augmented-depth", "canny-intensity", "canny-depth"])
def test_image_modes_need_only_the_sensor(mode):
    full = corridor_state(0.0)
    sensor_only = State(Frame(index=0, timestamp=0.0, intrinsics=INTRINSICS, color=full.frame.color, depth=full.frame.depth))
    r = PhospheneRenderer(PhospheneConfig(mode=mode, levels=7))
    values = r.intensities(sensor_only)
    assert values.max() > 0
    steps = values * 6
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # seven levels
    if mode != "augmented-depth":
        np.testing.assert_array_equal(values, r.intensities(full))


def test_augmented_depth_removes_the_floor_and_keeps_the_box():
    r_depth = PhospheneRenderer(PhospheneConfig(mode="depth"))
    r_aug = PhospheneRenderer(PhospheneConfig(mode="augmented-depth"))
    state = corridor_state(0.0)
    ahead, xy = floor_points(r_aug, state)
    d, a = r_depth.intensities(state), r_aug.intensities(state)
    # phosphenes whose whole box is floor near the camera: lit in depth, dark without the floor
    near_floor = ahead & (np.abs(xy[:, 1]) < 0.8) & (xy[:, 0] < 2.5)
    assert np.mean(d[near_floor] > 0) > 0.95 and np.mean(a[near_floor] == 0) > 0.95
    assert a.sum() > 0


def test_wall_obstacles_lights_the_box_from_the_state_alone():
    state = corridor_state(0.0, images=False)
    r = PhospheneRenderer(PhospheneConfig(mode="wall-obstacles", levels=7))
    values = r.intensities(state)
    assert values.max() > 0
    T = state.world_from_camera
    centre = np.array([BOX[:, 0].mean(), BOX[:, 1].mean(), 0.4])
    c = T[:3, :3].T @ (centre - T[:3, 3])
    nearest = np.argmin(np.hypot(*(r.modes.camera.normalised - c[:2] / c[2]).T))
    assert values[nearest] > 0
    # nearer obstacles are brighter: the same box seen from 1.5 m closer
    closer = r.intensities(corridor_state(1.5, images=False))
    T2 = corridor_state(1.5, images=False).world_from_camera
    c2 = T2[:3, :3].T @ (centre - T2[:3, 3])
    nearest2 = np.argmin(np.hypot(*(r.modes.camera.normalised - c2[:2] / c2[2]).T))
    assert closer[nearest2] > values[nearest]


def test_chess_floor_without_scene_is_dark():
    full = corridor_state(0.0)
    sensor_only = State(Frame(index=0, timestamp=0.0, intrinsics=INTRINSICS, color=full.frame.color, depth=full.frame.depth))
    assert PhospheneRenderer(PhospheneConfig(mode="chess-floor")).intensities(sensor_only).max() == 0
    # the combined mode still shows the walls and the box from the depth image
    assert PhospheneRenderer(PhospheneConfig(mode="chess-floor-wall-obstacles")).intensities(sensor_only).max() > 0


def test_wall_planes_light_only_above_the_floor():
    from navaid import WallPlane

    state = corridor_state(0.0, images=False)
    state.obstacles = []
    state.walls = [WallPlane(plane_abs=np.array([0.0, 1.0, 0.0, WALL_Y]))]  # y = −1.2 (right wall)
    r = PhospheneRenderer(PhospheneConfig(mode="wall-obstacles", levels=7))
    values = r.intensities(state)
    T = state.world_from_camera
    d = r.modes.camera.rays_camera @ T[:3, :3].T
    t_wall = (-WALL_Y - T[1, 3]) / d[:, 1]
    z_wall = T[2, 3] + t_wall * d[:, 2]
    sees_wall = (t_wall > 0) & (z_wall > 0) & (z_wall < T[2, 3] + 0.5) & (t_wall * np.linalg.norm(d, axis=1) < 4.0)
    assert sees_wall.sum() > 50
    np.testing.assert_array_equal(values > 0, sees_wall)


def test_config_builds_every_kind_of_map(tmp_path):
    from navaid_plugins.phosphene import build_map

    csv = tmp_path / "map.csv"
    csv.write_text("x_deg,y_deg\n" + "".join(f"{x},{y}\n" for x in range(-10, 11, 2) for y in range(-8, 9, 2)))
    assert len(build_map(PhospheneConfig(map_csv=str(csv)))) == 99
    assert len(build_map(PhospheneConfig(preset="argus-ii"))) == 60
    hexa = build_map(PhospheneConfig(phosphenes=484, grid="hex", field="circle", fov_deg=30, aspect=1))
    assert len(hexa) == 484
    dropped = build_map(PhospheneConfig(phosphenes=1000, dropout=0.2, position_noise_deg=0.2, seed=3))
    assert 700 < len(dropped) < 900
    # every map renders the chess floor of the corridor
    for cfg in (PhospheneConfig(map_csv=str(csv)), PhospheneConfig(preset="argus-ii"), PhospheneConfig(phosphenes=484, grid="hex", field="circle")):
        values = PhospheneRenderer(cfg).intensities(corridor_state(0.0, images=False))
        assert values.max() == 1.0


def test_seven_levels_keep_white_and_gray_squares():
    values = PhospheneRenderer(PhospheneConfig(levels=7, ceiling_lines=False)).intensities(corridor_state(0.0, images=False))
    assert set(np.unique(values)) == {0.0, 0.5, 1.0}
    values = PhospheneRenderer(PhospheneConfig(levels=7, gray_level=0.3, ceiling_lines=False)).intensities(corridor_state(0.0, images=False))
    assert set(np.unique(values)) == {0.0, 2 / 6, 1.0}  # gray rounded to the nearest of the 7 levels
