"""NCC-RANSAC on synthetic organised clouds, rendered sim frames (ToF and 640×480 RGB-D) and real
SR4000 frames."""

from __future__ import annotations

import numpy as np

from navaid import Frame, Intrinsics
from navaid_plugins.gmm_recognizer.cloud import organised_cloud
from navaid_plugins.gmm_recognizer.dataset import patch_truth
from navaid_plugins.gmm_recognizer.ncc_ransac import segment_planes
from navaid_plugins.gmm_recognizer.recognizer import analyse

from .conftest import labelled, sr4000_frames

INTR = Intrinsics(width=176, height=144, fx=220.0, fy=220.0, cx=87.5, cy=71.5)


def _depth_of_plane(n: np.ndarray, d: float) -> np.ndarray:
    """Depth (m) of the plane n·X + d = 0 seen through every pixel of INTR."""
    u, v = np.meshgrid(np.arange(INTR.width), np.arange(INTR.height))
    rays = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones(u.shape)], axis=-1)
    return (-d / (rays @ n)).astype(np.float32)


def test_coplanar_but_disconnected_patches_are_split():
    # a frontal wall at 2 m with a 60-px gap (no return) in the middle: one plane, two patches
    depth = _depth_of_plane(np.array([0.0, 0.0, -1.0]), 2.0)
    depth[:, 58:118] = 0.0
    rng = np.random.default_rng(0)
    depth[depth > 0] += rng.normal(0, 0.003, int((depth > 0).sum())).astype(np.float32)
    segs = segment_planes(organised_cloud(Frame(0, 0.0, INTR, depth=depth)))
    assert len(segs) == 2
    for s in segs:
        assert abs(abs(s.plane[2]) - 1.0) < 0.01 and abs(abs(s.plane[3]) - 2.0) < 0.02
    cols = [set(np.unique(s.pixels % INTR.width)) for s in segs]
    assert max(cols[0]) < 58 or min(cols[0]) >= 118
    assert not cols[0] & cols[1]


def test_normal_coherence_separates_a_step():
    # floor 1.0 m below the camera up to z = 3.5 m, a 20 cm riser there, the step's top beyond:
    # two parallel planes and the riser between them, each its own patch
    v = np.arange(INTR.height, dtype=np.float64)
    ry = (v - INTR.cy) / INTR.fy
    z = np.zeros_like(ry)
    floor = ry > 1.0 / 3.5
    riser = (ry > 0.8 / 3.5) & ~floor
    top = (ry > 0.8 / 5.5) & ~floor & ~riser
    z[floor] = 1.0 / ry[floor]
    z[riser] = 3.5
    z[top] = 0.8 / ry[top]
    depth = np.repeat(z[:, None], INTR.width, axis=1).astype(np.float32)
    segs = segment_planes(organised_cloud(Frame(0, 0.0, INTR, depth=depth)))
    planes = {(round(abs(s.plane[1])), round(abs(s.plane[2])), round(abs(s.plane[3]), 2)) for s in segs}
    # the riser faces the camera 3.5 m away; the floor and the step's top are horizontal
    assert planes == {(0, 1, 3.5), (1, 0, 1.0), (1, 0, 0.8)}
    assert sum(s.pixels.size for s in segs) > 0.9 * (depth > 0).sum() - 8 * INTR.width
    for s in segs:
        assert np.all(np.abs(s.points @ s.plane[:3] + s.plane[3]) < 0.03)


def test_rendered_tof_frame_segments_into_pure_patches():
    lf = labelled("wall", 0)
    a = analyse(lf.frame)
    truth = patch_truth(a, lf.class_labels)
    assert {"wall", "ground"} <= set(truth) or "wall" in truth
    step = a.cloud.step
    grid = lf.class_labels[::step, ::step].reshape(-1)
    big = [p for p in a.patches if p.pixels.size > 500]
    assert big
    for p in big:
        counts = np.bincount(grid[p.pixels], minlength=256)
        assert counts.max() / p.pixels.size > 0.95


def test_rgbd_fast_path_subsamples_640x480():
    lf = labelled("hallway", 0, mode="rgbd")
    assert lf.frame.depth.shape == (480, 640)
    a = analyse(lf.frame)
    assert a.cloud.step == 4 and a.cloud.shape == (120, 160)
    truth = patch_truth(a, lf.class_labels)
    assert truth.count("hallway") >= 2 and "ground" in truth


def test_real_sr4000_frame_has_floor_and_wall_planes():
    frame = sr4000_frames()[0]
    a = analyse(frame)
    assert a.level.source == "plane"
    assert len(a.patches) >= 3
    floor = a.patches[a.ground_index]
    assert floor.O < np.radians(5) and floor.A > 1.0
    assert 0.3 < a.level.camera_height < 1.2
    assert any(p.O > np.radians(85) and p.A > 0.5 for p in a.patches)


def test_noisy_regions_whose_plane_contains_the_rays_are_dropped():
    """Low-confidence regions are fitted by least squares; a thin strip of far floor seen at a
    grazing angle (beyond a table, from the head) has its noise along the rays, and its plane
    contained the rays (a 26° slope: a false flight of stairs down, which made the table top the
    ground). Such planes are dropped: the floor is found and the camera height is right."""
    from navaid_plugins.gmm_recognizer.ncc_ransac import NccRansacParams

    lf = labelled("table", 20)  # head camera 1.58 m, 9° down, a table in front of the far wall
    a = analyse(lf.frame)
    noisy = a.cloud.noisy.reshape(-1)
    limit = np.sin(np.radians(NccRansacParams().noisy_ray_deg))
    for s in a.segments:
        if noisy[s.pixels].all():
            ray = (s.points / np.linalg.norm(s.points, axis=1, keepdims=True)).mean(axis=0)
            assert abs(s.plane[:3] @ ray) >= limit * np.linalg.norm(ray)
    assert a.ground_index is not None and abs(a.level.camera_height - lf.spec.camera_height) < 0.05
