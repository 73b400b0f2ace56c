"""The free-space polygon construction (paper §3.3 steps (a)–(d)) against a dense ray sweep."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import shapely.geometry as sg

from navaid.metrics.polygon import polygon_area, polygon_iou
from navaid_plugins.free_space.boxes import ORIENTED_AREA_RATIO, box_corners, floor_box
from navaid_plugins.free_space.polygon import cast_rays, free_space_polygon

HALF_FOV = np.deg2rad(29.0)


def _dense_visibility(origin, heading, boxes, max_range, n=3000) -> np.ndarray:
    """Reference: the origin plus the hits of n evenly spaced rays over the FoV."""
    ang = np.linspace(heading + HALF_FOV, heading - HALF_FOV, n)
    starts = np.concatenate(boxes) if boxes else np.zeros((0, 2))
    ends = np.concatenate([np.roll(b, -1, axis=0) for b in boxes]) if boxes else np.zeros((0, 2))
    d = cast_rays(np.asarray(origin, float), ang, starts, ends, max_range)
    ring = origin + d[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.vstack([origin, ring])


def _boxes(spec):
    return [box_corners(np.array(lo, float), np.array(hi, float)) for lo, hi in spec]


def test_without_obstacles_the_polygon_is_the_fov_sector():
    poly = free_space_polygon(np.zeros(2), 0.3, HALF_FOV, [], max_range=10.0)
    np.testing.assert_allclose(poly[0], [0.0, 0.0])
    assert polygon_area(poly) == pytest.approx(100.0 * HALF_FOV, rel=2e-3)  # r²·(2·half)/2
    assert np.allclose(np.linalg.norm(poly[1:], axis=1), 10.0)


@pytest.mark.parametrize(
    "spec,heading",
    [
        ([((3, -0.5), (4, 0.5))], 0.0),
        ([((3, -0.5), (4, 0.5)), ((3.5, 0.3), (5, 1.0))], 0.1),  # overlapping boxes: step (a) crossings
        ([((2, 1.0), (8, 1.2)), ((2, -1.2), (8, -1.0)), ((6, -1.0), (6.2, 1.0))], 0.0),  # corridor + end wall
        ([((1.0, -3), (1.5, 3)), ((4, -0.2), (4.5, 0.2))], 0.0),  # wall across the view (fully blocked)
        ([((0.5, 0.5), (1.0, 1.2)), ((2.0, -1.5), (2.6, -0.4)), ((5, 2), (6, 3)), ((7, -1), (7.5, 1))], -0.2),
    ],
)
def test_matches_a_dense_ray_sweep(spec, heading):
    boxes = _boxes(spec)
    origin = np.zeros(2)
    poly = free_space_polygon(origin, heading, HALF_FOV, boxes, max_range=10.0, arc_step=np.deg2rad(0.5))
    ref = _dense_visibility(origin, heading, boxes, 10.0)
    shape = sg.Polygon(poly)
    assert shape.is_valid, "the boundary order of steps (c)–(d) must give a simple polygon"
    assert polygon_iou(poly, ref) > 0.995
    # none of the boxes is inside the free space
    for b in boxes:
        assert shape.intersection(sg.Polygon(b)).area < 1e-6



def test_a_limit_segment_bounds_the_polygon_with_exact_crossings():
    """``limit`` (the floor line at the depth range) ends the rays like a box edge; where a box
    crosses it, the crossing is a vertex (step (a)), so the polygon is the sector cut by the
    half-plane, minus the box, exactly."""
    boxes = _boxes([((3.8, 0.4), (4.6, 0.9))])
    limit = np.array([[4.2, -20.0], [4.2, 20.0]])
    poly = free_space_polygon(np.zeros(2), 0.0, HALF_FOV, boxes, max_range=10.0, limit=limit)
    sector = sg.Polygon(_dense_visibility(np.zeros(2), 0.0, [], 10.0))
    half_plane = sg.box(-1.0, -20.0, 4.2, 20.0)
    # the box and the region it hides from the origin (the hull of it and its copy scaled ×3)
    hidden = sg.MultiPoint(np.vstack([boxes[0], 3.0 * boxes[0]])).convex_hull
    expected = sector.intersection(half_plane).difference(hidden)
    shape = sg.Polygon(poly)
    assert shape.is_valid
    assert shape.symmetric_difference(expected).area < 2e-3 * expected.area
    assert np.max(poly[:, 0]) <= 4.2 + 1e-9
    assert np.min(np.linalg.norm(poly - [4.2, 0.4], axis=1)) < 1e-4  # the box's edge meets the line


def test_a_turned_cluster_gets_its_turned_rectangle_an_aligned_one_its_aligned_box():
    rng = np.random.default_rng(0)
    local = rng.uniform([-0.4, -0.25], [0.4, 0.25], size=(300, 2))  # a 0.8 × 0.5 m box's points
    for angle_deg, expected_area in ((30.0, 0.86 * 0.56), (0.0, None)):
        a = np.deg2rad(angle_deg)
        xy = np.array([2.0, 1.0]) + local @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
        lo, hi = xy.min(axis=0) - 0.03, xy.max(axis=0) + 0.03
        box = floor_box(xy, lo, hi, 0.03)
        shape = sg.Polygon(box)
        assert shape.is_valid and shape.exterior.is_ccw
        assert shape.buffer(1e-6).contains(sg.MultiPoint(xy))  # every point inside
        if expected_area is None:
            np.testing.assert_array_equal(box, box_corners(lo, hi))
        else:
            assert shape.area == pytest.approx(expected_area, rel=0.02)  # not the 1.5× larger aligned box
            assert shape.area < 0.7 * float(np.prod(hi - lo))


def test_an_l_shaped_cluster_keeps_its_aligned_box():
    """A drop's edge (along y) joined to the foot of a side wall (along x), as on stairs-down
    seed 21: the minimum-area rectangle is a smaller diagonal one reaching out into the free
    floor; the axis-aligned box is kept."""
    rng = np.random.default_rng(1)
    edge = np.column_stack([4.5 + rng.normal(0, 0.03, 150), rng.uniform(-0.7, 0.72, 150)])
    foot = np.column_stack([rng.uniform(4.5, 5.65, 200), 0.87 + rng.normal(0, 0.005, 200)])
    xy = np.vstack([edge, foot])
    lo, hi = xy.min(axis=0) - 0.01, xy.max(axis=0) + 0.01
    _, (w, h), angle = cv2.minAreaRect(xy.astype(np.float32))
    assert (w + 0.02) * (h + 0.02) < ORIENTED_AREA_RATIO * np.prod(hi - lo) and 20 < abs(angle) < 70  # smaller, diagonal
    np.testing.assert_array_equal(floor_box(xy, lo, hi, 0.01), box_corners(lo, hi))

def test_vertices_run_clockwise_from_the_left_fov_edge():
    boxes = _boxes([((3, -0.5), (4, 0.5)), ((6, 1), (6.5, 2))])
    poly = free_space_polygon(np.zeros(2), 0.0, HALF_FOV, boxes, max_range=10.0)
    ang = np.arctan2(poly[1:, 1], poly[1:, 0])
    assert ang[0] == pytest.approx(HALF_FOV) and ang[-1] == pytest.approx(-HALF_FOV)
    assert np.all(np.diff(ang) <= 1e-5), "clockwise = non-increasing angle α"
    assert sg.Polygon(poly).exterior.is_ccw is False


def test_same_angle_vertices_are_ordered_near_to_far_and_far_to_near():
    # a box in the middle: on its left edge the boundary goes far → near, on its right near → far
    boxes = _boxes([((3, -0.5), (3.5, 0.5))])
    poly = free_space_polygon(np.zeros(2), 0.0, HALF_FOV, boxes, max_range=10.0)
    r = np.linalg.norm(poly[1:], axis=1)
    ang = np.arctan2(poly[1:, 1], poly[1:, 0])
    left = np.isclose(ang, np.arctan2(0.5, 3.0), atol=1e-4)
    right = np.isclose(ang, np.arctan2(-0.5, 3.0), atol=1e-4)
    assert left.sum() == 2 and right.sum() == 2
    assert r[left][0] > r[left][1]  # far (10 m) then the corner
    assert r[right][0] < r[right][1]  # the corner then far


# -- the compiled kernels against independent references ----------------------------------------


@pytest.mark.parametrize("dims", [2, 3])
def test_cell_components_are_numbered_as_ndimage_label(dims):
    from scipy import ndimage

    from navaid_plugins.free_space.kernels import label_cells

    rng = np.random.default_rng(dims)
    for _ in range(60):
        cells = rng.integers(0, rng.integers(2, 12), size=(int(rng.integers(1, 300)), dims)) + rng.integers(-4, 4, size=dims)
        c = cells - cells.min(axis=0)
        grid = np.zeros(tuple(c.max(axis=0) + 1), bool)
        grid[tuple(c.T)] = True
        labels, _ = ndimage.label(grid, structure=np.ones((3,) * dims, bool))
        np.testing.assert_array_equal(label_cells(cells.astype(np.int64)), labels[tuple(c.T)] - 1)


def test_percentiles_and_median_are_numpys():
    from navaid_plugins.free_space import _percentiles

    rng = np.random.default_rng(0)
    for n in [1, 2, 3, 7, 25, 100, 1001, 8000]:
        x = np.round(rng.normal(size=n) * 3.0, 2 if n % 2 else 6)
        got = _percentiles(x, [2.0, 98.0, 99.5, 99.9], median=True)
        assert got == [*map(float, np.percentile(x, [2.0, 98.0, 99.5, 99.9])), float(np.median(x))]


def test_voxel_centroids_and_group_reductions():
    from navaid_plugins.free_space.kernels import group_extents, group_means
    from navaid_plugins.free_space.obstacles import voxel_downsample

    rng = np.random.default_rng(1)
    for spread in (0.3, 3.0, 300.0):  # a small grid (counting sort) and a sparse one (merge sort)
        pts = rng.uniform(-spread, spread, (3000, 3))
        centroids, voxel_of = voxel_downsample(pts, 0.1)
        keys = np.floor(pts / 0.1).astype(np.int64)
        uniq, ref_of = np.unique(keys, axis=0, return_inverse=True)  # lexicographic = flat-key order
        np.testing.assert_array_equal(voxel_of, ref_of.ravel())
        ref = np.array([pts[ref_of.ravel() == v].mean(axis=0) for v in range(len(uniq))])
        np.testing.assert_allclose(centroids, ref, rtol=0, atol=1e-12)
        group = rng.integers(-1, 5, len(pts))
        lo, hi = group_extents(np.ascontiguousarray(pts[:, :2]), group, 5)
        means = group_means(pts, group, 5)
        for g in range(5):
            np.testing.assert_array_equal(lo[g], pts[group == g, :2].min(axis=0))
            np.testing.assert_array_equal(hi[g], pts[group == g, :2].max(axis=0))
            np.testing.assert_allclose(means[g], pts[group == g].mean(axis=0), rtol=0, atol=1e-12)
