"""The free-space polygon construction (paper §3.3 steps (a)–(d)) against a dense ray sweep."""

from __future__ import annotations

import numpy as np
import pytest
import shapely.geometry as sg

from navaid.metrics.polygon import polygon_area, polygon_iou
from navaid_plugins.free_space.polygon import box_corners, cast_rays, free_space_polygon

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
