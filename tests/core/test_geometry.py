"""navaid.geometry: the inside test against an independent crossing-number count."""

from __future__ import annotations

import numpy as np

from navaid.geometry import point_segment_distance, points_in_polygon


def _crossings(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Reference even-odd test: count the polygon edges a ray towards +x crosses."""
    inside = np.zeros(len(points), bool)
    for (x0, y0), (x1, y1) in zip(polygon, np.roll(polygon, -1, axis=0)):
        straddles = (y0 > points[:, 1]) != (y1 > points[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x0 + (points[:, 1] - y0) * (x1 - x0) / (y1 - y0)
        inside ^= straddles & (points[:, 0] < x_at)
    return inside


def test_star_bow_tie_and_square_agree_with_the_crossing_count():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    r = 2 + 0.8 * np.sin(7 * t) + 0.3 * rng.random(t.size)
    star = np.c_[r * np.cos(t), r * np.sin(t)]
    bow_tie = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], float)  # self-crossing: even-odd
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    points = rng.uniform(-3, 3, (50_000, 2))
    for polygon in (star, bow_tie, square):
        got = points_in_polygon(points, polygon)
        assert got.dtype == bool and got.shape == (len(points),)
        assert np.array_equal(got, _crossings(points, polygon))
    assert points_in_polygon(np.array([[0.5, 0.5], [1.5, 0.5]]), square).tolist() == [True, False]


def test_degenerate_inputs():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert points_in_polygon(np.zeros((0, 2)), square).shape == (0,)
    assert not points_in_polygon(np.array([[0.5, 0.5]]), square[:2]).any()


def test_point_segment_distance():
    d = point_segment_distance(np.array([[0.5, 1.0], [-1.0, 0.0], [3.0, 4.0]]), np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    assert np.allclose(d, [1.0, 1.0, np.hypot(2.0, 4.0)])
