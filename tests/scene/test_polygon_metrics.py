"""navaid.metrics.polygon against exact areas and shapely (the test oracle; navaid/ uses numpy)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely.geometry as sg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from navaid.metrics.polygon import (
    MANHATTAN_SYMMETRIES,
    intersection_area,
    manhattan_error_deg,
    plane_normal_error_deg,
    polygon_area,
    polygon_camera_to_world,
    polygon_iou,
    unsafe_area,
)

SQUARE = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
L_SHAPE = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], float)


def test_area_is_exact_for_both_orientations():
    assert polygon_area(SQUARE) == 4.0
    assert polygon_area(SQUARE[::-1]) == 4.0
    assert polygon_area(L_SHAPE) == 5.0
    assert polygon_area(np.vstack([SQUARE, SQUARE[:1]])) == 4.0  # closed ring


def test_intersection_of_overlapping_squares():
    shifted = SQUARE + [1.0, 1.0]
    assert intersection_area(SQUARE, shifted) == pytest.approx(1.0, rel=1e-3)
    assert polygon_iou(SQUARE, shifted) == pytest.approx(1.0 / 7.0, rel=1e-3)
    assert intersection_area(SQUARE, SQUARE + [5.0, 0.0]) == 0.0


def test_non_convex_intersection_and_unsafe_area():
    # the L-shape against the square [0.5, 2.5]²: the notch of the L is outside
    sq = SQUARE + 0.5
    truth = sg.Polygon(L_SHAPE).intersection(sg.Polygon(sq)).area
    assert intersection_area(L_SHAPE, sq) == pytest.approx(truth, rel=1e-3)
    m2, frac = unsafe_area(sq, L_SHAPE)
    assert m2 == pytest.approx(4.0 - truth, rel=1e-3)
    assert frac == pytest.approx((4.0 - truth) / 4.0, rel=1e-3)
    assert unsafe_area(L_SHAPE, L_SHAPE)[0] == pytest.approx(0.0, abs=1e-3)


def _star(rng: np.random.Generator, n: int) -> np.ndarray:
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.5, 5.0, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1) + rng.uniform(-1, 1, 2)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 40), st.integers(3, 40))
def test_intersection_matches_shapely_on_random_star_polygons(seed, na, nb):
    rng = np.random.default_rng(seed)
    a, b = _star(rng, na), _star(rng, nb)
    pa, pb = sg.Polygon(a), sg.Polygon(b)
    assume(pa.is_valid and pb.is_valid)  # the oracle needs simple polygons
    expected = pa.intersection(pb).area
    got = intersection_area(a, b)
    # scanline error bound: row spacing × half the summed perimeters
    lo = max(a[:, 1].min(), b[:, 1].min())
    hi = min(a[:, 1].max(), b[:, 1].max())
    bound = max(hi - lo, 0) / 4000 * (pa.length + pb.length) / 2
    assert abs(got - expected) <= bound + 1e-9
    assert got <= min(pa.area, pb.area) + bound + 1e-9


def test_polygon_camera_to_world():
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]  # camera looking along world +x
    T[:3, 3] = [1.0, 2.0, 1.5]
    pts = np.array([[0.0, 1.5, 2.0], [1.0, 1.5, 3.0]])  # on the floor 1.5 m below
    np.testing.assert_allclose(polygon_camera_to_world(pts, T), [[3.0, 2.0], [4.0, 1.0]])


def test_plane_normal_error():
    assert plane_normal_error_deg([0, 0, 1, 0], [0, 0, 1, 5]) == pytest.approx(0.0)
    tilted = [0, np.sin(np.radians(3)), np.cos(np.radians(3)), 0]
    assert plane_normal_error_deg([0, 0, 1, 0], tilted) == pytest.approx(3.0)
    assert plane_normal_error_deg([0, 0, 1, 0], [0, 0, -1, 0]) == pytest.approx(180.0)


def _rz(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_manhattan_error_symmetries():
    assert len(MANHATTAN_SYMMETRIES) == 24
    assert all(abs(np.linalg.det(S) - 1) < 1e-12 for S in MANHATTAN_SYMMETRIES)
    R = _rz(20.0)
    assert manhattan_error_deg(_rz(21.5), R) == pytest.approx(1.5)
    # a quarter turn about z is a full error unless the labels of x/y do not matter
    assert manhattan_error_deg(_rz(110.0), R) == pytest.approx(90.0)
    assert manhattan_error_deg(_rz(110.0), R, "yaw") == pytest.approx(0.0, abs=1e-6)
    # z swapped with x: only the full group forgives it
    swap = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.0]])
    assert manhattan_error_deg(swap @ R, R, "yaw") > 45
    assert manhattan_error_deg(swap @ R, R, "full") == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError):
        manhattan_error_deg(R, R, "bogus")
