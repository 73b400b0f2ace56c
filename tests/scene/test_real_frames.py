"""manhattan-floor + free-space on real RGB-D and ToF frames from ../shared/data (internal-use data,
read in place, never copied).

Checks: a floor plane with a plausible normal and camera height, its inlier ratio; the labelled
obstacles (the hand-labelled foot mask; image regions of the box and the chair) are reported as
obstacles and lie outside the free-space polygon; the visible floor in front of them is inside it.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely.geometry as sg
from shapely import contains_xy

from navaid_plugins.free_space import FreeSpacePlugin
from navaid_plugins.manhattan_floor import ManhattanFloor

from .conftest import data_path, floor_xy_abs, read_first_frame, run_scene_plugins

CAMERA_UP = np.array([0.0, -1.0, 0.0])


def _cloud(frame) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (H·W, 3) of every pixel and their validity."""
    k = frame.intrinsics
    z = frame.depth.astype(np.float64)
    v, u = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    pts = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=-1).reshape(-1, 3)
    return pts, (z > 0).ravel()


def _coverage(state, pts_cam: np.ndarray) -> tuple[float, float]:
    """(fraction of the points inside some obstacle footprint, fraction inside the polygon)."""
    xy = floor_xy_abs(pts_cam, state)
    boxes = [sg.Polygon(o.footprint_abs) for o in state.obstacles]
    in_box = np.zeros(len(xy), bool)
    for b in boxes:
        in_box |= contains_xy(b, xy[:, 0], xy[:, 1])
    free = sg.Polygon(state.free_space.polygon_abs)
    return float(in_box.mean()), float(contains_xy(free, xy[:, 0], xy[:, 1]).mean())


def _heights(state, pts_cam):
    plane = state.floor.plane_camera
    return pts_cam @ plane[:3] + plane[3]


def _visible_floor_covered(state, pts_cam: np.ndarray, samples: int = 1500) -> float:
    """Fraction of floor points inside the horizontal FoV that no obstacle footprint hides from
    the user (the segment from the polygon's origin to them crosses none) that the polygon covers."""
    k = state.frame.intrinsics
    R = state.world_from_camera[:3, :3]
    heading = np.arctan2(R[1, 2], R[0, 2])  # optical axis projected on the floor (pitch ignored)
    xy = floor_xy_abs(pts_cam, state)
    origin = state.free_space.polygon_abs[0]
    rel = np.angle(np.exp(1j * (np.arctan2(xy[:, 1] - origin[1], xy[:, 0] - origin[0]) - heading)))
    xy = xy[np.abs(rel) < np.arctan(k.cx / k.fx) - 0.01]  # inside the horizontal FoV wedge
    rng = np.random.default_rng(0)
    xy = xy[rng.choice(len(xy), size=min(samples, len(xy)), replace=False)]
    boxes = [sg.Polygon(o.footprint_abs) for o in state.obstacles if not sg.Polygon(o.footprint_abs).contains(sg.Point(*origin))]
    seen = [p for p in xy if not any(sg.LineString([origin, p]).intersects(b) for b in boxes)]
    assert len(seen) > 100
    free = sg.Polygon(state.free_space.polygon_abs).buffer(1e-6)
    return float(np.mean([free.contains(sg.Point(*p)) for p in seen]))


def test_structure_sensor_floor_and_foot():
    import cv2

    root = data_path("structure_sensor_floor_foot_vcu")
    frame = read_first_frame(
        path=str(root),
        intrinsics=dict(width=640, height=480, fx=531.78, fy=531.78, cx=319.5, cy=239.5),
        depth_scale=0.001,
    )
    state = run_scene_plugins(frame, [ManhattanFloor(), FreeSpacePlugin()])
    floor = state.floor
    n, d = floor.plane_camera[:3], floor.plane_camera[3]
    assert abs(np.linalg.norm(n) - 1) < 1e-9
    # a camera pitched down at a floor 0.4–1.2 m away: up has a −y and a −z component
    assert n @ CAMERA_UP > np.cos(np.radians(70)) and n[2] < 0
    assert 0.2 < d < 1.2
    assert 0.5 < floor.inlier_ratio < 0.95  # most of the image is floor, the foot is ~10 %

    pts, valid = _cloud(frame)
    mask = cv2.imread(str(root / "c_216_mask.png"), cv2.IMREAD_GRAYSCALE).ravel() >= 128
    h = _heights(state, pts)
    foot = pts[mask & valid & (h > 0.06)]  # the shoe above the floor tolerance (5 cm)
    assert len(foot) > 5000
    in_box, in_free = _coverage(state, foot)
    assert in_box > 0.9, f"only {in_box:.0%} of the foot is inside an obstacle footprint"
    assert in_free < 0.01, f"{in_free:.1%} of the foot is inside the free space"
    assert any(o.height > 0.03 for o in state.obstacles)
    floor_pts = pts[~mask & valid & (np.abs(h) < 0.02)]
    assert _visible_floor_covered(state, floor_pts) > 0.95


def test_d435_floor_box_and_chair():
    root = data_path("vreloc_d435_single_frame")
    frame = read_first_frame(
        path=str(root), intrinsics=dict(width=640, height=480, fx=615.0, fy=615.0, cx=320.0, cy=240.0), depth_scale=0.001
    )
    state = run_scene_plugins(frame, [ManhattanFloor(), FreeSpacePlugin()])
    floor = state.floor
    n, d = floor.plane_camera[:3], floor.plane_camera[3]
    # robot-height camera looking level: up ≈ −y, about 0.2 m above the floor
    assert n @ CAMERA_UP > np.cos(np.radians(10))
    assert 0.1 < d < 0.5
    assert 0.2 < floor.inlier_ratio < 0.6
    pts, valid = _cloud(frame)
    h = _heights(state, pts)
    v, u = np.divmod(np.arange(len(pts)), 640)
    regions = {
        "box": (u < 220) & (v > 160) & (v < 400),  # the cardboard box on the left
        "chair": (u > 540) & (u < 630) & (v > 170) & (v < 290),  # the chair on the right
    }
    for label, region in regions.items():
        obj = pts[region & valid & (h > 0.06) & (h < d + 0.25)]  # within reach: below the camera + 0.3 m
        obj = obj[np.abs(obj[:, 2] - np.median(obj[:, 2])) < 0.3]  # the object, not what is behind it
        assert len(obj) > 500, label
        in_box, in_free = _coverage(state, obj)
        assert in_box > 0.9, f"{label}: only {in_box:.0%} inside an obstacle footprint"
        assert in_free < 0.01, f"{label}: {in_free:.1%} inside the free space"
    floor_pts = pts[valid & (np.abs(h) < 0.02)]
    assert _visible_floor_covered(state, floor_pts) > 0.95


@pytest.mark.parametrize(
    "relative", ["slam_matlab_VRO_Translation/Y1", "slam_matlab_VRO_Translation/Y4", "visual_odometry_bdat/d1_0724.bdat"]
)
def test_sr4000_floor_and_boxes(relative):
    root = data_path("sr4000_vcu_samples")
    pytest.importorskip("navaid_plugins.recording.sr4000", reason="the SR4000 reader of the recording sensor")
    frame = read_first_frame(path=str(root / relative))
    assert (frame.intrinsics.width, frame.intrinsics.height) == (176, 144)
    state = run_scene_plugins(frame, [ManhattanFloor(), FreeSpacePlugin()])
    n, d = state.floor.plane_camera[:3], state.floor.plane_camera[3]
    assert n @ CAMERA_UP > np.cos(np.radians(35))  # cane camera pitched down a little
    assert 0.3 < d < 1.2  # cane-height camera
    assert state.floor.inlier_ratio > 0.3
    pts = frame.points.reshape(-1, 3).astype(np.float64)
    valid = frame.depth.ravel() > 0
    h = _heights(state, pts)
    tall = pts[valid & (h > 0.2) & (h < d + 0.2) & (pts[:, 2] < 4.0)]  # the boxes / walls
    assert len(tall) > 200
    _, in_free = _coverage(state, tall)
    assert in_free < 0.01, f"{in_free:.1%} of the boxes/walls inside the free space"
    assert any(o.height > 0.2 and o.distance < 4.0 for o in state.obstacles)
