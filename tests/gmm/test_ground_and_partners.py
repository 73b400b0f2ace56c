"""The camera height from what the ground patches and the walls' feet show, a box face whose foot
is below the view, and the hallway's partner wall (synthetic patches of known geometry)."""

from __future__ import annotations

import numpy as np

from navaid_plugins.gmm_recognizer.hlf import extract_hlf
from navaid_plugins.gmm_recognizer.llf import compute_llf
from navaid_plugins.gmm_recognizer.patches import Patch, _bottom_cut
from navaid_plugins.gmm_recognizer.up import FOOT_RANK, ground_height

UP = np.array([0.0, -1.0, 0.0])  # camera frame (y down, z forward), the camera held level


def _wall(depth_m: float, below_m: np.ndarray, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(plane, points) of a wall ``depth_m`` ahead, its points at heights ``below_m`` below the
    camera and lateral positions ``xs`` (camera frame)."""
    pts = np.stack([xs, below_m, np.full(xs.size, depth_m)], 1)
    return np.array([0.0, 0.0, -1.0, depth_m]), pts


def test_ground_height_is_where_the_floor_patch_points_are():
    """A far floor 1.7 m below a head camera, seen 3–6 m ahead, whose fitted plane is tilted 3°
    (range noise at a grazing angle): the camera height is the patch's points' depth (1.7 m), not
    its plane extrapolated to the camera's foot (0.16–0.31 m off)."""
    zs, xs = np.meshgrid(np.linspace(3.0, 6.0, 31), np.linspace(-1.0, 1.0, 21))
    pts = np.stack([xs.ravel(), np.full(xs.size, 1.7), zs.ravel()], 1)
    tilt = np.radians(3.0)
    n = np.array([0.0, -np.cos(tilt), -np.sin(tilt)])  # up, tilted towards the camera
    plane = np.array([*n, -float(n @ pts.mean(axis=0))])
    assert abs(plane[3] / (n @ UP) - 1.7) > 0.15  # the plane at the camera's foot
    h, index, source = ground_height(UP, [plane], [2.0], [pts], None)
    assert index == 0 and source == "patch" and abs(h - 1.7) < 1e-6


def test_feet_bound_reaches_the_strip_of_wall_beside_a_table():
    """A head camera over a table sees no floor: the wall behind the table is seen down to 1.2 m
    below the camera, and down to 1.6 m only in a narrow strip (under 1 % of its points) beside the
    table. The camera is at least 1.6 m high (the wall's deepest points, a few stray ones aside);
    the 99th percentile of the wall's depths said 1.2 m."""
    ys, xs = np.meshgrid(np.linspace(-0.8, 1.2, 41), np.linspace(-1.5, 1.5, 91))
    strip_y, strip_x = np.meshgrid(np.linspace(1.2, 1.6, 9), np.linspace(1.45, 1.5, 3))
    below = np.concatenate([ys.ravel(), strip_y.ravel()])
    lateral = np.concatenate([xs.ravel(), strip_x.ravel()])
    assert strip_y.size < 0.01 * below.size and strip_y.size > FOOT_RANK
    wall = _wall(3.0, below, lateral)
    h, index, source = ground_height(UP, [wall[0]], [6.0], [wall[1]], None)
    assert source == "feet" and index is None and 1.5 <= h <= 1.6


def test_a_small_floor_patch_at_the_walls_foot_is_the_ground():
    """No large horizontal patch: a 0.08 m² strip of floor 1.7 m below the camera, where the wall
    ends, is the ground (before, the camera height was bounded by the wall's foot); the same strip
    0.5 m above the wall's foot is not (it is no lower than what the walls show)."""
    ys, xs = np.meshgrid(np.linspace(-0.8, 1.7, 51), np.linspace(-1.5, 1.5, 61))
    wall = _wall(3.5, ys.ravel(), xs.ravel())
    for depth, is_ground in ((1.7, True), (1.2, False)):
        zs, xf = np.meshgrid(np.linspace(3.2, 3.45, 6), np.linspace(-0.2, 0.2, 9))
        strip = (np.array([0.0, -1.0, 0.0, depth]), np.stack([xf.ravel(), np.full(xf.size, depth), zs.ravel()], 1))
        h, index, source = ground_height(UP, [wall[0], strip[0]], [7.5, 0.08], [wall[1], strip[1]], None)
        if is_ground:
            assert index == 1 and source == "patch" and abs(h - 1.7) < 1e-6
        else:
            assert index is None and source == "feet" and abs(h - 1.7) < 1e-6


def test_bottom_cut_marks_patches_leaving_the_image_at_the_bottom():
    h = 144
    leaves = np.full(40, h - 2)  # the grid normals stop a pixel short of the border
    leaves[:10] = -1  # columns without the patch do not count
    assert _bottom_cut(leaves, h, 3)
    ends = np.full(40, 100)
    ends[:15] = h - 1
    assert not _bottom_cut(ends, h, 3)


def _face(bottom_cut: bool, z0: float = 0.36) -> Patch:
    """A box's front face 2 m ahead (level frame, x forward), 0.68 m wide, seen from ``z0`` to
    0.81 m above the ground, its top a depth edge."""
    ys, zs = np.meshgrid(np.linspace(-0.34, 0.34, 15), np.linspace(z0, 0.81, 9))
    pts = np.stack([np.full(ys.size, 2.0), ys.ravel(), zs.ravel()], 1)
    return Patch(0, np.array([-1.0, 0.0, 0.0]), 2.0, pts, pts, pts.mean(axis=0), np.arange(len(pts)), np.pi / 2,
                 0.68 * (0.81 - z0), 0.81, np.array([0.68, 0.81 - z0]), True, 0, bottom_cut)


def test_a_box_face_whose_foot_is_below_the_view_is_parallelepiped_shaped():
    """A cane camera pitched a little down before a box 0.86 m high: the image's bottom border
    cuts its face 0.36 m above the floor, so the face's lowest point does not show it standing on
    the ground; its top is free. With its lower edge on the image border it has the free-edge
    parallelepiped-shape; the same face ending in view 0.36 m above the ground (hanging) has none."""
    for cut, shaped in ((True, True), (False, False)):
        patches = [_face(cut)]
        hlf = extract_hlf(patches, compute_llf(patches), None, "assumed")
        assert (4 in hlf.vectors[0]) == shaped


def _side_wall(index: int, y: float, x0: float, x1: float, normal_y: float) -> Patch:
    """A vertical wall along x at lateral position ``y`` (level frame), 0–2 m high."""
    xs, zs = np.meshgrid(np.linspace(x0, x1, 21), np.linspace(0.0, 2.0, 11))
    pts = np.stack([xs.ravel(), np.full(xs.size, y), zs.ravel()], 1)
    n = np.array([0.0, normal_y, 0.0])
    return Patch(index, n, -float(n @ pts[0]), pts, pts, pts.mean(axis=0), np.arange(len(pts)), np.pi / 2,
                 2.0 * (x1 - x0), 2.0, np.array([x1 - x0, 2.0]), False, 0)


def test_hallway_partner_is_the_other_side_wall_not_a_nearer_fragment():
    """A corridor 1.8 m wide: the left wall's parallel face-to-face partner is the right wall
    (HLF-2 d = 1.8 m), not a small parallel fragment 0.7 m from it (a strip of mixed pixels)."""
    left = _side_wall(0, 0.9, 1.0, 5.0, -1.0)
    right = _side_wall(1, -0.9, 1.5, 4.5, 1.0)
    xs, zs = np.meshgrid(np.linspace(2.0, 2.9, 10), np.linspace(1.5, 1.65, 3))
    pts = np.stack([xs.ravel(), np.full(xs.size, 0.2), zs.ravel()], 1)
    fragment = Patch(2, np.array([0.0, 1.0, 0.0]), -0.2, pts, pts, pts.mean(axis=0), np.arange(len(pts)), np.pi / 2,
                     0.04, 1.65, np.array([0.9, 0.15]), False, 0)
    patches = [left, right, fragment]
    hlf = extract_hlf(patches, compute_llf(patches), None, "assumed")
    assert hlf.Q[1, 0, 1] and hlf.Q[1, 0, 2]  # both are face-to-face with it
    assert abs(hlf.vectors[0][2][3] - 1.8) < 1e-6


def _wall_piece(index: int, y0: float, y1: float) -> Patch:
    """A piece of a wall 3 m ahead (level frame, x forward) from ``y0`` to ``y1`` along it, standing
    on the floor, 1.5 m of it in view, one free side (the opening beside it)."""
    ys, zs = np.meshgrid(np.linspace(y0, y1, 9), np.linspace(0.02, 1.5, 11))
    pts = np.stack([np.full(ys.size, 3.0), ys.ravel(), zs.ravel()], 1)
    return Patch(index, np.array([-1.0, 0.0, 0.0]), 3.0, pts, pts, pts.mean(axis=0), np.arange(len(pts)), np.pi / 2,
                 1.5 * (y1 - y0), 1.5, np.array([y1 - y0, 1.48]), False, 1)


def test_a_wall_piece_beside_a_doorway_is_no_box_face():
    """A 0.3 m piece of wall beside a 0.9 m opening, coplanar with the wall on the opening's other
    side: co-planar with distance d (HLF-1, a doorway), and its free side is the opening's jamb,
    so it has no free-edge parallelepiped-shape; alone (no coplanar partner) it has."""
    jamb, other = _wall_piece(0, 0.45, 0.75), _wall_piece(1, -1.95, -0.45)
    patches = [jamb, other]
    hlf = extract_hlf(patches, compute_llf(patches), None, "patch")
    assert 1 in hlf.vectors[0] and abs(hlf.vectors[0][1][3] - 0.9) < 0.05
    assert 4 not in hlf.vectors[0]
    alone = [jamb]
    hlf = extract_hlf(alone, compute_llf(alone), None, "patch")
    assert 4 in hlf.vectors[0]
