"""Features on known geometry: Basic Features of the ground and walls, the LLF matrices'
properties, the step-shape HLF of a rendered staircase and the box's parallelepiped-shape."""

from __future__ import annotations

import numpy as np

from navaid_plugins.gmm_recognizer.dataset import patch_truth
from navaid_plugins.gmm_recognizer.hlf import HLF_DIMS
from navaid_plugins.gmm_recognizer.recognizer import analyse

from .conftest import labelled


def _stairway_up(n: int = 6):
    """The first Type I stairway scenes going up (with their analyses)."""
    out = []
    for i in range(n):
        lf = labelled("stairway", i, kind="type1", seed=0)
        if lf.spec.dims["up"]:
            out.append((lf, analyse(lf.frame)))
    return out


def test_basic_features_of_ground_and_wall():
    lf = labelled("ground", 0)
    a = analyse(lf.frame)
    truth = patch_truth(a, lf.class_labels)
    # the up direction comes from the accelerometer; the camera height from the ground plane
    assert a.level.source == "imu"
    assert abs(a.level.camera_height - lf.spec.camera_height) < 0.05
    for p, t in zip(a.patches, truth):
        if p.pixels.size < 1000:
            continue
        if t == "ground":
            assert p.O < np.radians(3) and abs(p.H) < 0.06
        elif t == "wall":
            assert p.O > np.radians(87) and p.H > 0.3 and p.A > 0.3


def test_llf_matrices_are_consistent():
    lf, a = _stairway_up(2)[0]
    llf = a.llf
    n = len(a.patches)
    for m in (llf.plane_distance, llf.plane_angle, llf.parallel_distance):
        assert m.shape == (n, n) and np.allclose(m, m.T)
    assert np.all(llf.plane_angle >= 0) and np.all(llf.plane_angle <= np.pi / 2 + 1e-9)
    assert np.all(llf.is_coplanar <= llf.is_parallel)
    assert not np.any(llf.is_parallel & llf.is_perpendicular)
    # a patch's projection distance to its own plane is ~0
    assert np.all(np.abs(np.diag(llf.projection_distance)) < 0.05)
    assert np.all((llf.projection_overlap_rate >= 0) & (llf.projection_overlap_rate <= 1 + 1e-6))


def test_rendered_staircase_gives_step_shape_hlfs():
    rises, runs = [], []
    for lf, a in _stairway_up(6):
        truth = patch_truth(a, lf.class_labels)
        riser, tread = lf.spec.dims["riser"], lf.spec.dims["tread"]
        for p, t, v in zip(a.patches, truth, a.hlf.vectors):
            if t != "stairway" or 3 not in v:
                continue
            assert len(v[3]) == HLF_DIMS[3]
            d = v[3][3]
            if p.O < np.radians(20):
                rises.append(d / riser)  # treads: d = the riser height
            else:
                runs.append(d / tread)  # risers: d = the tread depth
    assert len(rises) >= 5 and len(runs) >= 3
    assert abs(np.median(rises) - 1.0) < 0.15
    assert abs(np.median(runs) - 1.0) < 0.25


def test_box_faces_are_parallelepiped_shaped():
    found = 0
    for i in range(4):
        lf = labelled("parallelepiped", i, kind="type1", seed=0)
        a = analyse(lf.frame)
        truth = patch_truth(a, lf.class_labels)
        boxes = [i for i, t in enumerate(truth) if t == "parallelepiped"]
        with_hlf4 = [i for i in boxes if 4 in a.hlf.vectors[i]]
        for i in with_hlf4:
            partners = np.flatnonzero(a.hlf.Q[3, i])
            assert all(truth[j] == "parallelepiped" for j in partners)
        found += bool(with_hlf4)
        # no ground or wall patch is box-shaped
        assert not any(4 in a.hlf.vectors[i] for i, t in enumerate(truth) if t == "ground")
    assert found >= 3


def test_stairs_down_ground_is_where_the_user_stands():
    """On stairs going down the ground is the landing at the camera's foot when it is seen (not
    the lower landing), and it is no step-shape of its own (so a stairway object is mostly treads)."""
    seen, right = 0, 0
    for i in range(16):
        lf = labelled("stairway", i, kind="type1", seed=0)
        if lf.spec.dims["up"]:
            continue
        a = analyse(lf.frame)
        truth = patch_truth(a, lf.class_labels)
        h = lf.spec.camera_height
        landing = [p for p, t in zip(a.patches, truth) if t == "ground" and p.A > 0.1 and p.O < np.radians(10)
                   and abs(a.level.camera_height - p.centroid[2] - h) < 0.05]
        if not landing:
            continue  # the landing under the camera is out of view
        seen += 1
        right += abs(a.level.camera_height - h) < 0.05
        if a.ground_index is not None:
            assert 3 not in a.hlf.vectors[a.ground_index]
    assert seen >= 2 and right >= 0.8 * seen


def test_free_edges_of_a_box_seen_close():
    """A box face seen from close by (its top above the image) has free left/right edges: the
    range jumps to the wall behind; the floor's edges at the walls are not free."""
    faces = 0
    for i in range(10):
        lf = labelled("parallelepiped", i, kind="type1", seed=0)
        a = analyse(lf.frame)
        truth = patch_truth(a, lf.class_labels)
        for p, t in zip(a.patches, truth):
            if t == "parallelepiped" and p.O > np.radians(70) and p.pixels.size > 1500 and p.free_sides:
                faces += 1
            if t == "ground" and p.pixels.size > 3000:
                assert not p.free_top
    assert faces >= 2


def _plane_patch(normal, d, points):
    """(plane [n, d], points) of a synthetic camera-frame patch."""
    return np.array([*normal, d], float), np.asarray(points, float)


def test_ground_is_not_above_the_foot_of_a_wall():
    """Camera frame (y down, z forward), up = −y. A wall 3 m ahead seen from 0 to 1.6 m below the
    camera and no floor: the camera is at least 1.6 m high (a head camera), not the assumed
    0.8 m. A 1.5 m² horizontal patch 0.75 m below the camera with the same wall reaching 0.85 m
    below it is a table top, not the ground."""
    from navaid_plugins.gmm_recognizer.up import ground_height

    up = np.array([0.0, -1.0, 0.0])
    ys, xs = np.meshgrid(np.linspace(-1.0, 1.6, 27), np.linspace(-1.5, 1.5, 31))
    wall = _plane_patch([0.0, 0.0, -1.0], 3.0, np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 3.0)], 1))
    h, index, source = ground_height(up, [wall[0]], [7.8], [wall[1]], None)
    assert source == "feet" and index is None and abs(h - 1.6) < 0.03
    zs, xs2 = np.meshgrid(np.linspace(1.2, 2.4, 13), np.linspace(-0.6, 0.6, 13))
    top = _plane_patch([0.0, -1.0, 0.0], 0.75, np.stack([xs2.ravel(), np.full(xs2.size, 0.75), zs.ravel()], 1))
    h, index, source = ground_height(up, [wall[0], top[0]], [7.8, 1.5], [wall[1], top[1]], None)
    assert index is None and source == "feet" and abs(h - 1.6) < 0.03
    # the same top with the wall seen only down to 0.9 m below the camera is the ground
    high = wall[1][wall[1][:, 1] <= 0.9]
    h, index, source = ground_height(up, [wall[0], top[0]], [5.0, 1.5], [high, top[1]], None)
    assert index == 1 and source == "patch" and abs(h - 0.75) < 1e-6


def test_a_flight_in_view_bounds_no_ground():
    """A patch sloped like a flight (30°, 2 m²) going 2 m down from the camera's foot: the
    stairwell goes below the floor the user stands on, so its depth is no lower bound of the
    camera height (with no ground patch the assumed height stays)."""
    from navaid_plugins.gmm_recognizer.up import ground_height

    up = np.array([0.0, -1.0, 0.0])
    s, xs = np.meshgrid(np.linspace(0.0, 4.0, 41), np.linspace(-0.6, 0.6, 13))
    slope = np.radians(30.0)
    pts = np.stack([xs.ravel(), 0.8 + s.ravel() * np.sin(slope), 1.0 + s.ravel() * np.cos(slope)], 1)
    n = np.array([0.0, -np.cos(slope), np.sin(slope)])
    flight = (np.array([*n, -float(n @ pts[0])]), pts)
    h, index, source = ground_height(up, [flight[0]], [4.8], [flight[1]], None, default_height_m=0.8)
    assert source == "assumed" and index is None and h == 0.8


def test_a_box_face_rests_on_the_floor_a_screen_hangs_over_its_desk():
    """A vertical face whose lower edge is within REST_GAP_M of the horizontal patch it is
    side-above (HLF-5) rests on it: a box face on the floor keeps its free-edge
    parallelepiped-shape; a monitor's screen, 12 cm above its desk on a stand, hangs
    over it: no free-edge parallelepiped-shape, no step-shape."""
    from navaid_plugins.gmm_recognizer.hlf import BOX_SIDE_M, FACE_M, OVERHANG_M, REST_GAP_M, STANDING_M

    resting = hanging = 0
    for cls in ("parallelepiped", "monitor"):
        for i in range(12):
            lf = labelled(cls, i, kind="type1", seed=0)
            a = analyse(lf.frame)
            for p, (t, purity), v in zip(a.patches, patch_truth(a, lf.class_labels, True), a.hlf.vectors):
                if t != cls or purity < 0.9 or 5 not in v or v[5][4] >= OVERHANG_M:
                    continue
                partners = np.flatnonzero(a.hlf.Q[4, p.index])
                below = min(partners, key=lambda j: p.min_height - a.patches[j].centroid[2])
                gap = np.percentile(p.points[:, 2], 2) - a.patches[below].centroid[2]
                if t == "monitor":
                    assert gap >= REST_GAP_M and not a.hlf.Q[3, p.index, p.index] and 3 not in v
                    hanging += 1
                elif gap < REST_GAP_M and p.min_height < STANDING_M and p.size.min() >= FACE_M and (p.free_top or 0 < p.free_sides and p.size[0] <= BOX_SIDE_M):
                    assert 4 in v
                    resting += 1
    assert resting >= 2 and hanging >= 3


def test_a_table_top_over_an_assumed_ground_is_above_with_distance():
    """A cane camera held level over a table sees neither the floor nor the foot of the wall
    behind it: the ground's height is only assumed (the configured camera height), and the top
    is above it with d = its height (HLF-6), as over a measured or bounded ground."""
    from navaid_plugins.gmm_recognizer.hlf import extract_hlf
    from navaid_plugins.gmm_recognizer.llf import compute_llf
    from navaid_plugins.gmm_recognizer.patches import Patch

    xs, ys = np.meshgrid(np.linspace(1.0, 1.8, 17), np.linspace(-0.5, 0.5, 21))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.72)], 1)
    top = Patch(0, np.array([0.0, 0.0, 1.0]), -0.72, pts, pts[::4], pts.mean(axis=0), np.arange(len(pts)), 0.0, 0.8, 0.72,
                np.array([1.0, 0.8]), True, 0)
    for source in ("assumed", "feet", "patch"):
        hlf = extract_hlf([top], compute_llf([top]), None, source)
        assert 6 in hlf.vectors[0] and abs(hlf.vectors[0][6][3] - 0.72) < 1e-9


def test_a_small_landing_at_the_top_of_stairs_down_is_the_ground():
    """Camera frame, up = −y: a cane camera 0.8 m above the landing at the top of a stairway
    going down sees only a 0.06 m² strip of it, then two treads 0.17 m apart below it and the
    lower landing 1.7 m below it: the strip (under ``min_area_m2``) is the ground, not the lower
    landing."""
    from navaid_plugins.gmm_recognizer.up import LANDING_AREA_M2, ground_height

    up = np.array([0.0, -1.0, 0.0])

    def level(depth, z0, z1):
        xs, zs = np.meshgrid(np.linspace(-0.5, 0.5, 11), np.linspace(z0, z1, 6))
        return _plane_patch([0.0, -1.0, 0.0], depth, np.stack([xs.ravel(), np.full(xs.size, depth), zs.ravel()], 1))

    landing, t1, t2, lower = level(0.8, 0.3, 0.36), level(0.97, 0.7, 0.95), level(1.14, 1.0, 1.25), level(2.5, 3.0, 4.0)
    patches = [landing, t1, t2, lower]
    areas = [0.06, 0.25, 0.25, 1.0]
    assert LANDING_AREA_M2 <= areas[0] < 0.1
    h, index, source = ground_height(up, [p[0] for p in patches], areas, [p[1] for p in patches], None)
    assert index == 0 and source == "patch" and abs(h - 0.8) < 1e-6
    # without the treads below it the strip is no landing: the lowest large patch is the ground
    h, index, _ = ground_height(up, [landing[0], lower[0]], [0.06, 1.0], [landing[1], lower[1]], None)
    assert index == 1 and abs(h - 2.5) < 1e-6


def test_a_low_box_top_with_a_free_far_edge_is_no_tread():
    """A horizontal patch a riser's height (0.2 m) above the ground: a step-shape with the ground
    when its far edge meets something (the next riser of a stairway going up), none when its far
    edge is free (a low box's top: the surface ends there in space)."""
    from navaid_plugins.gmm_recognizer.hlf import extract_hlf
    from navaid_plugins.gmm_recognizer.llf import compute_llf
    from navaid_plugins.gmm_recognizer.patches import Patch

    def horizontal(index, z, x0, x1, free_top):
        xs, ys = np.meshgrid(np.linspace(x0, x1, 13), np.linspace(-0.4, 0.4, 9))
        pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], 1)
        edge = pts[(xs.ravel() == x0) | (xs.ravel() == x1) | (np.abs(ys.ravel()) == 0.4)]
        return Patch(index, np.array([0.0, 0.0, 1.0]), -z, pts, edge, pts.mean(axis=0), np.arange(len(pts)), 0.0,
                     (x1 - x0) * 0.8, z, np.array([0.8, x1 - x0]), free_top, 0)

    for free_top, has_step in ((False, True), (True, False)):
        ground, top = horizontal(0, 0.0, 0.5, 1.4, False), horizontal(1, 0.2, 1.5, 2.0, free_top)
        hlf = extract_hlf([ground, top], compute_llf([ground, top]), 0, "patch")
        assert (3 in hlf.vectors[1]) == has_step


def test_a_box_face_resting_on_the_box_below_is_parallelepiped_shaped():
    """A stack seen from close by: the upper box's face (0.5–0.9 m high, a free side) rests on the
    lower box's top (at 0.5 m, in front of it), so it has the free-edge parallelepiped-shape as a
    face standing on the floor would; floating 0.3 m above that top it has none."""
    from navaid_plugins.gmm_recognizer.hlf import extract_hlf
    from navaid_plugins.gmm_recognizer.llf import compute_llf
    from navaid_plugins.gmm_recognizer.patches import Patch

    def face(z0):
        ys, zs = np.meshgrid(np.linspace(-0.3, 0.3, 13), np.linspace(z0, z0 + 0.4, 9))
        pts = np.stack([np.full(ys.size, 2.0), ys.ravel(), zs.ravel()], 1)
        return Patch(0, np.array([-1.0, 0.0, 0.0]), 2.0, pts, pts, pts.mean(axis=0), np.arange(len(pts)), np.pi / 2, 0.24,
                     z0 + 0.4, np.array([0.6, 0.4]), False, 1)

    xs, ys = np.meshgrid(np.linspace(1.6, 2.0, 9), np.linspace(-0.4, 0.4, 9))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.5)], 1)
    top = Patch(1, np.array([0.0, 0.0, 1.0]), -0.5, pts, pts, pts.mean(axis=0), np.arange(len(pts)), 0.0, 0.32, 0.5,
                np.array([0.8, 0.4]), True, 2)
    for z0, shaped in ((0.5, True), (0.8, False)):
        patches = [face(z0), top]
        hlf = extract_hlf(patches, compute_llf(patches), None, "patch")
        assert (4 in hlf.vectors[0]) == shaped
