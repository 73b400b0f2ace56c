"""manhattan-floor and free-space on ray-cast box worlds with known geometry (tests/scene/boxworld)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely.geometry as sg

from navaid import State
from navaid.metrics.polygon import manhattan_error_deg, plane_normal_error_deg, polygon_camera_to_world
from navaid_plugins.free_space import FreeSpacePlugin
from navaid_plugins.manhattan_floor import ManhattanFloor

from .boxworld import BoxWorld, camera_rotation, floor_plane_camera

WORLD = BoxWorld(obstacles=[((2.5, -0.6, 0.0), (3.1, 0.2, 0.7)), ((4.0, 0.8, 0.0), (4.8, 1.6, 0.75))])


def _run(plugins, frame, pose=None) -> State:
    state = State(frame)
    if pose is not None:
        state.set("pose", pose)
    for p in plugins:
        for k, v in (p.process(state) or {}).items():
            state.set(k, v)
    return state


@pytest.mark.parametrize("yaw_deg,pitch_deg,roll_deg", [(0, 30, 0), (17, 25, 2), (-25, 35, -3), (40, 20, 1)])
def test_orientation_and_floor_from_one_frame(yaw_deg, pitch_deg, roll_deg):
    R = camera_rotation(*np.deg2rad([yaw_deg, pitch_deg, roll_deg]))
    frame = WORLD.render((0.0, 0.0, 1.6), R, noise=0.0015)
    state = _run([ManhattanFloor()], frame)
    T_true = frame.ground_truth_pose
    assert plane_normal_error_deg(state.floor.plane_camera, floor_plane_camera(T_true)) < 1.0
    assert state.floor.plane_camera[3] == pytest.approx(1.6, abs=0.03)
    assert 0.2 < state.floor.inlier_ratio < 0.9
    # x is the Manhattan direction nearest the camera's front: world +x for |yaw| < 45°
    assert manhattan_error_deg(state.world_from_camera, T_true) < 1.0
    walls = state.walls
    assert walls and all(abs(w.plane_abs[2]) < 1e-9 for w in walls)


def test_carried_by_the_pose_while_looking_at_the_ceiling():
    """With odometry the floor survives frames in which it is not visible."""
    plugin = ManhattanFloor(ManhattanFloor.Config(lines_every=5))
    T0 = None
    errors, floor_err = [], []
    pitches = [30, 20, 5, -15, -25, -25, -15, 5, 20, 30]
    for k, pitch in enumerate(pitches):
        R = camera_rotation(np.deg2rad(5 + 2 * k), np.deg2rad(pitch), 0.0)
        frame = WORLD.render((0.2 * k, 0.0, 1.6), R, index=k, noise=0.0015)
        T = frame.ground_truth_pose
        T0 = T if T0 is None else T0
        state = _run([plugin], frame, pose=np.linalg.inv(T0) @ T)
        assert state.floor is not None, f"frame {k}: floor lost"
        errors.append(manhattan_error_deg(state.world_from_camera, T))
        floor_err.append(plane_normal_error_deg(state.floor.plane_camera, floor_plane_camera(T)))
        assert state.floor.plane_camera[3] == pytest.approx(1.6, abs=0.05)
    assert max(errors) < 2.0 and max(floor_err) < 2.0  # the bars
    assert plugin.stats["floor_carried"] >= 2  # the upward frames used the carried floor
    # the translation follows the odometry: t_Abs,k = R_Abs,0 · t_0,k
    np.testing.assert_allclose(np.linalg.norm(state.world_from_camera[:3, 3]), 0.2 * (len(pitches) - 1), atol=1e-6)


def test_free_space_excludes_the_obstacles_and_stays_in_the_room():
    R = camera_rotation(np.deg2rad(10), np.deg2rad(30), 0.0)
    frame = WORLD.render((0.0, 0.0, 1.6), R, noise=0.0015)
    state = _run([ManhattanFloor(), FreeSpacePlugin()], frame)
    T = frame.ground_truth_pose
    poly_w = polygon_camera_to_world(state.free_space.polygon_camera, T)
    free = sg.Polygon(poly_w)
    assert free.is_valid
    # the polygon's vertices lie on the floor plane (camera frame)
    plane = state.floor.plane_camera
    np.testing.assert_allclose(state.free_space.polygon_camera @ plane[:3] + plane[3], 0.0, atol=1e-9)
    for fp in WORLD.footprints():
        assert free.intersection(sg.Polygon(fp)).area < 0.01
    room = sg.box(*WORLD.room_lo, *WORLD.room_hi)
    assert free.difference(room).area < 0.01 * free.area
    # the visible floor in front of the obstacles is free: a point 1.5 m ahead
    assert free.contains(sg.Point(1.5, 0.2))
    # both obstacles reported, with floor-projected footprints, heights and distances
    found = []
    for fp in WORLD.footprints():
        target = sg.Polygon(fp)
        hits = [o for o in state.obstacles if sg.Polygon(o.footprint_abs).intersects(target)]
        found.append(bool(hits))
        for o in hits:
            assert 0.0 < o.height < 0.9
            assert o.distance > 2.0
    assert all(found)


def test_a_box_whose_top_goes_under_the_image_is_taken_to_reach_the_user():
    """A 0.4 m box beside the user, 0.8–1.7 m ahead: a camera 1.65 m up pitched 15° down sees
    only the far 0.2 m of its top (the rest is under the image's bottom edge), as corridor seed
    79 did at its start. The polygon keeps out the whole box, not only the part in view (before:
    the floor between the user and that part was free); a box whose near side is in view is not
    grown (the floor before it stays free)."""
    world = BoxWorld(obstacles=[((0.8, -0.9, 0.0), (1.7, -0.55, 0.4)), ((3.0, 0.3, 0.0), (3.6, 0.9, 0.5))])
    frame = world.render((0.0, 0.0, 1.65), camera_rotation(0.0, np.deg2rad(15.0)))
    state = _run([ManhattanFloor(), FreeSpacePlugin()], frame)
    poly = sg.Polygon(polygon_camera_to_world(state.free_space.polygon_camera, frame.ground_truth_pose))
    low = sg.box(0.8, -0.9, 1.7, -0.55)
    assert poly.intersection(low).area <= 0.01 * low.area, poly.intersection(low).area / low.area
    assert poly.contains(sg.box(1.5, 0.3, 2.9, 0.9))  # the floor before the far box
