"""Plücker geometry (§2) and the polygon–ray test (§4.1) against brute force."""

from __future__ import annotations

import numpy as np
import shapely
from scipy.spatial.transform import Rotation

from navaid_plugins.phosphene.plucker import (
    convex_hull_ccw,
    line_transform,
    lines_through_points,
    points_in_polygon,
    rays_hitting_polygon,
    side,
    transform_lines,
    transform_plane,
)


def random_pose(rng) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng.integers(1 << 31)).as_matrix()
    T[:3, 3] = rng.normal(0, 2, 3)
    return T


def star_polygon(rng, n=14, centre=(3.0, 0.5)) -> np.ndarray:
    """A random non-convex star-shaped polygon (counter-clockwise)."""
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    radii = rng.uniform(0.5, 4.0, n)
    return np.column_stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])


def test_line_transform_moves_lines_like_their_points():
    rng = np.random.default_rng(0)
    T = random_pose(rng)
    p, q = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    moved = transform_lines(T, lines_through_points(p, q))
    direct = lines_through_points(p @ T[:3, :3].T + T[:3, 3], q @ T[:3, :3].T + T[:3, 3])
    np.testing.assert_allclose(moved, direct, atol=1e-12)
    G = line_transform(T)
    np.testing.assert_allclose(G[:3, 3:], 0.0)  # G = [[R, 0], [[t]x R, R]]


def test_plane_transform_keeps_points_on_the_plane():
    rng = np.random.default_rng(1)
    T = random_pose(rng)
    plane = np.array([0.2, -0.3, 0.93, 1.4])
    plane /= np.linalg.norm(plane[:3])
    # points on the plane in frame b
    basis = np.linalg.svd(plane[None, :3])[2][1:]
    pts = -plane[3] * plane[:3] + rng.normal(size=(6, 2)) @ basis
    moved = transform_plane(T, plane)
    pts_a = pts @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(pts_a @ moved[:3] + moved[3], 0.0, atol=1e-12)


def test_side_is_zero_for_meeting_lines_and_changes_sign_across():
    a = lines_through_points(np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]))
    meeting = lines_through_points(np.array([[0.5, -1, 0]]), np.array([[0.5, 1, 0]]))
    above = lines_through_points(np.array([[0.5, -1, 1]]), np.array([[0.5, 1, 1]]))
    below = lines_through_points(np.array([[0.5, -1, -1]]), np.array([[0.5, 1, -1]]))
    assert abs(side(a, meeting)[0, 0]) < 1e-12
    assert np.sign(side(a, above)[0, 0]) == -np.sign(side(a, below)[0, 0]) != 0


def test_convex_hull_is_counter_clockwise_and_contains_the_polygon():
    rng = np.random.default_rng(2)
    poly = star_polygon(rng)
    hull = convex_hull_ccw(poly)
    area2 = np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area2 > 0
    assert shapely.Polygon(hull).buffer(1e-9).contains(shapely.Polygon(poly))


def brute_force(rays_origin, rays_dir, polygon, plane):
    """Ray–plane intersection with t > 0, then shapely's point-in-polygon."""
    n, u0 = plane[:3], plane[3]
    denom = rays_dir @ n
    t = -(rays_origin @ n + u0) / denom
    pts = rays_origin + t[:, None] * rays_dir
    front = denom < 0  # travelling against the normal: sees the front
    inside = shapely.contains_xy(shapely.Polygon(polygon), pts[:, 0], pts[:, 1])
    return (t > 0) & front & inside, pts[:, :2]


def test_ten_thousand_random_rays_agree_with_brute_force():
    rng = np.random.default_rng(3)
    total, hits = 0, 0
    for trial in range(10):
        polygon = star_polygon(rng, n=int(rng.integers(5, 25)))
        if trial % 2:
            normal = np.array([rng.normal(0, 0.1), rng.normal(0, 0.1), 1.0])  # a slightly tilted floor
        else:
            normal = np.array([0.0, 0.0, 1.0])
        normal /= np.linalg.norm(normal)
        plane = np.append(normal, rng.uniform(-0.3, 0.3))
        centre = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(1.2, 2.0)])
        # aimed at the polygon's surroundings on the floor, a fifth of them flipped upwards
        lo, hi = polygon.min(axis=0) - 1.0, polygon.max(axis=0) + 1.0
        targets = np.column_stack([rng.uniform(lo, hi, (1000, 2)), np.zeros(1000)])
        directions = targets - centre
        directions[rng.random(1000) < 0.2] *= -1.0
        rays = np.concatenate([directions, np.cross(centre, directions)], axis=1)
        hit, pts = rays_hitting_polygon(rays, polygon, plane)
        expected, expected_pts = brute_force(np.broadcast_to(centre, directions.shape), directions, polygon, plane)
        np.testing.assert_array_equal(hit, expected)
        np.testing.assert_allclose(pts[hit], expected_pts[hit], atol=1e-9)
        assert np.all(np.isnan(pts[~hit]))
        total += len(rays)
        hits += int(hit.sum())
    assert total == 10000
    assert 1000 < hits < 9000  # both outcomes well represented


def test_polygon_seen_from_behind_is_not_hit():
    square = np.array([[1.0, -1], [3, -1], [3, 1], [1, 1]])
    centre = np.array([0.0, 0.0, 1.6])
    down = np.array([[2.0, 0.0, -1.6]])
    rays = np.concatenate([down, np.cross(centre, down)], axis=1)
    assert rays_hitting_polygon(rays, square, np.array([0, 0, 1.0, 0]))[0][0]
    # the same plane with its front facing down: the camera above sees its back
    assert not rays_hitting_polygon(rays, square, np.array([0, 0, -1.0, 0]))[0][0]
    # the upward ray whose backward extension would cross the square
    up = -down
    rays_up = np.concatenate([up, np.cross(centre, up)], axis=1)
    assert not rays_hitting_polygon(rays_up, square, np.array([0, 0, 1.0, 0]))[0][0]


def test_points_in_polygon_matches_shapely():
    rng = np.random.default_rng(4)
    poly = star_polygon(rng, n=20)
    pts = rng.uniform(-2, 8, (5000, 2))
    np.testing.assert_array_equal(points_in_polygon(pts, poly), shapely.contains_xy(shapely.Polygon(poly), pts[:, 0], pts[:, 1]))
