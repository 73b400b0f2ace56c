"""Rendering: plausible depth in every scene, ToF shapes and ranges, the stride-2 ray casting
equals full ray casting, and the ground-truth pose puts the back-projected depth on the scene's
surfaces (checked against an independent Open3D mesh of the scene's boxes)."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest

from navaid_plugins.sim import SimConfig, SimSensor
from navaid_plugins.sim.render import render

from .conftest import SCENES


def backproject(depth: np.ndarray, intr) -> np.ndarray:
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(np.float64)
    return np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)


def independent_mesh(scene) -> o3d.t.geometry.RaycastingScene:
    """The scene's boxes as Open3D boxes, placed with Open3D's own transforms."""
    rc = o3d.t.geometry.RaycastingScene()
    for item in scene.items:
        for box in item.boxes:
            m = o3d.geometry.TriangleMesh.create_box(*box.size)
            m.translate(-np.asarray(box.size) / 2)
            m.rotate(o3d.geometry.get_rotation_matrix_from_xyz((0, 0, box.yaw)), center=(0, 0, 0))
            m.translate(box.center)
            rc.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m))
    return rc


@pytest.mark.parametrize("name", SCENES)
def test_depth_is_plausible(straight_frames, name):
    _, frames = straight_frames[name]
    for f in frames:
        assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
        assert f.depth.shape == (480, 640) and f.depth.dtype == np.float32
        valid = f.depth > 0
        assert valid.mean() > 0.4, f"{name}: only {valid.mean():.2f} of the pixels have depth"
        assert f.depth[valid].min() >= 0.5 and f.depth.max() <= 4.5
        # textured: the colour image has gradients everywhere, not flat paint
        gray = f.color.astype(np.float32).mean(axis=2)
        assert np.abs(np.diff(gray, axis=1)).mean() > 1.5
        assert f.truth["labels"].shape == (480, 640)


@pytest.mark.parametrize("name", ["office", "stairs-up", "cluttered"])
def test_stride_two_matches_full_ray_casting(straight_frames, name):
    """Coarse-to-fine casting sees what casting every pixel sees: where the faces differ they
    are coplanar (overlapping boxes, where Open3D's choice is arbitrary), so the depth is the
    same; and it casts far fewer rays."""
    sensor, frames = straight_frames[name]
    T = frames[1].ground_truth_pose
    full = render(sensor._geom, T, sensor.intrinsics, stride=1)
    fast = render(sensor._geom, T, sensor.intrinsics, stride=2)
    mismatch = (full.face != fast.face).mean()
    assert mismatch < 1e-3, f"{mismatch:.4%} of the pixels see another face"
    assert (full.labels != fast.labels).mean() < 1e-3
    assert np.abs(full.depth - fast.depth).max() < 1e-5
    same = full.face == fast.face
    assert np.array_equal(full.color[same], fast.color[same])
    assert full.recast_fraction == 1.0 and fast.recast_fraction < 0.2


def test_coarse_to_fine_casting_keeps_thin_features():
    """A 1.5 cm pole 4 m away is 2 px wide: narrower than the coarse sample steps (16, 8, 4 px),
    it is still in the image (the face-edge test, not the samples, decides where to look), in
    RGB-D and in ToF mode."""
    from navaid_plugins.sim.render import SceneGeometry
    from navaid_plugins.sim.scene import Box, Item, Scene

    room = [Item("wall", "wall", [Box.from_bounds((6, -5, 0), (6.2, 5, 3))]),
            Item("ground", "ground", [Box.from_bounds((-1, -5, -0.1), (6, 5, 0))])]
    pole = Item("pillar", "obstacle", [Box((4.0, 0.0131, 1.0), (0.015, 0.015, 2.0))])
    geom = SceneGeometry(Scene("pole", [*room, pole]), 0)
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # camera looking along +x
    T[:3, 3] = (0, 0, 1.2)
    for mode in ("rgbd", "tof"):
        intr = SimSensor(SimConfig(mode=mode))._intrinsics()
        full = render(geom, T, intr, stride=1)
        fast = render(geom, T, intr, stride=2)
        pole_id = 3
        assert (full.labels == pole_id).sum() > 10
        assert np.array_equal(full.labels, fast.labels) and np.array_equal(full.depth, fast.depth)


@pytest.mark.parametrize("name", SCENES)
def test_ground_truth_pose_puts_depth_on_surfaces(straight_frames, name):
    sensor, frames = straight_frames[name]
    mesh = independent_mesh(sensor.scene)
    for f in frames:
        pts = backproject(f.truth["depth_clean"], f.intrinsics)
        T = f.ground_truth_pose
        world = pts @ T[:3, :3].T + T[:3, 3]
        d = mesh.compute_distance(o3c.Tensor(world.astype(np.float32))).numpy()
        assert np.percentile(d, 99.9) < 2e-3, f"{name}: clean depth is {d.max():.3f} m off the surfaces"
        noisy = backproject(f.depth, f.intrinsics)
        dn = mesh.compute_distance(o3c.Tensor((noisy @ T[:3, :3].T + T[:3, 3]).astype(np.float32))).numpy()
        assert np.median(dn) < 0.02


def test_tof_mode_shapes_and_ranges():
    sensor = SimSensor(SimConfig(scene="cluttered", mode="tof", trajectory="straight", camera_height=0.8, pitch_deg=25, seed=1))
    f = sensor.frame_at(10)
    assert f.color is None
    assert f.depth.shape == f.amplitude.shape == f.confidence.shape == (144, 176)
    assert f.points.shape == (144, 176, 3) and f.points.dtype == np.float32
    intr = f.intrinsics
    assert np.degrees(2 * np.arctan(88 / intr.fx)) == pytest.approx(43.6, abs=0.01)
    assert np.degrees(2 * np.arctan(72 / intr.fy)) == pytest.approx(34.6, abs=0.01)
    assert np.array_equal(f.depth, f.points[..., 2])
    valid = f.depth > 0
    assert valid.mean() > 0.8
    ranges = np.linalg.norm(f.points, axis=-1)
    assert ranges[valid].min() >= 0.1 and ranges.max() < 5.0  # the SR4000's 5 m ambiguity range
    assert (f.amplitude >= 0).all() and 200 < np.median(f.amplitude[valid]) < 20000
    assert ((f.confidence >= 0) & (f.confidence <= 1)).all()
    assert (f.confidence[~valid] == 0).all() and np.median(f.confidence[valid]) > 0.5
    # the points are the rays' directions times the range: x/z and y/z are the pixel's
    v, u = 70, 100
    p = f.points[v, u]
    assert p[0] / p[2] == pytest.approx((u - intr.cx) / intr.fx, rel=1e-4)
    assert p[1] / p[2] == pytest.approx((v - intr.cy) / intr.fy, rel=1e-4)
    # measured ranges agree with the clean ones where the confidence is high
    good = f.confidence > 0.6
    clean = f.truth["depth_clean"]
    assert np.median(np.abs(f.depth[good] - clean[good])) < 0.01
    assert f.truth["labels"].shape == (144, 176)


@pytest.mark.parametrize("name", SCENES)
def test_scenes_are_closed(name):
    """No ray escapes a scene along its loop and turn (looking level): walls, floor and ceiling
    close it, doorways lead into rooms."""
    for traj in ("loop", "turn"):
        sensor = SimSensor(SimConfig(scene=name, trajectory=traj, seed=1, mode="tof", pitch_deg=0))
        sensor.open()
        for i in range(0, sensor.expected_frames(), 30):
            r = render(sensor._geom, sensor.pose_at(i * sensor.dt), sensor.intrinsics, stride=1)
            assert (r.face >= 0).all(), f"{name}/{traj} frame {i}: rays leave the scene"


def test_row_band_threads_give_the_same_frame():
    one = SimSensor(SimConfig(scene="office", seed=2, render_threads=1)).frame_at(12)
    three = SimSensor(SimConfig(scene="office", seed=2, render_threads=3)).frame_at(12)
    for key in ("color", "depth"):
        assert np.array_equal(getattr(one, key), getattr(three, key))
    assert np.array_equal(one.truth["labels"], three.truth["labels"])
