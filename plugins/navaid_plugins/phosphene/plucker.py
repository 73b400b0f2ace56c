"""Plücker geometry of the helmet paper (§2, §4.1).

A 3D line is L = (l, l̄): direction l and moment l̄ = p × l for any point p on it (so l·l̄ = 0);
rays are lines too, written Ξ = (ξ, ξ̄). Changes of reference (a pose T = [R t; 0 1] mapping
points of frame b into frame a):

* points: X_a = T X_b;
* planes U = (u, u₀) with u·X + u₀ = 0: U_a = T⁻ᵀ U_b;
* lines and rays: L_a = G L_b with G = [[R, 0], [[t]ₓ R, R]].

The side operator side(L, Ξ) = l·ξ̄ + l̄·ξ (eq. 1, the permuted inner product) is zero when the
two lines meet and its sign tells on which side of L the ray passes. A ray crosses the interior of
a convex polygon iff its side against every polygon side has the same sign; the sign says whether
the polygon is seen from its front or its back. With sides oriented counter-clockwise seen from
+n (the floor's up normal), a ray travelling against n (looking down on the floor) gets negative
sides against all of them, one travelling along n (seeing the back) positive ones; our sides run
counter-clockwise where the paper's run clockwise, which flips both signs.

:func:`rays_hitting_polygon` is the paper's polygon–ray intersection: the side test against the
convex hull's sides, then, for the rays that pass, the projected floor points and the even-odd
inside test for the (non-convex) polygon.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "cross",
    "skew",
    "line_transform",
    "transform_lines",
    "transform_plane",
    "lines_through_points",
    "side",
    "convex_hull_ccw",
    "points_in_polygon",
    "rays_hitting_polygon",
]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (3) of broadcastable arrays; np.cross without its per-call
    overhead, which dominates for the handful of vectors per frame here."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def skew(t: np.ndarray) -> np.ndarray:
    """[t]ₓ, the 3×3 matrix with [t]ₓ v = t × v."""
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def line_transform(T: np.ndarray) -> np.ndarray:
    """The 6×6 Plücker line transform G = [[R, 0], [[t]ₓ R, R]] of the pose T (4×4)."""
    R, t = T[:3, :3], T[:3, 3]
    G = np.zeros((6, 6))
    G[:3, :3] = R
    G[3:, :3] = skew(t) @ R
    G[3:, 3:] = R
    return G


def transform_lines(T: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """(M, 6) Plücker lines (l, l̄) of frame b expressed in frame a, T = T_a_b."""
    return np.asarray(lines, dtype=np.float64) @ line_transform(T).T


def transform_plane(T: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Plane U_b = (u, u₀) (4,) of frame b expressed in frame a: U_a = T⁻ᵀ U_b, T = T_a_b."""
    return np.linalg.inv(T).T @ np.asarray(plane, dtype=np.float64)


def lines_through_points(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(M, 6) Plücker lines from points p (M, 3) towards q (M, 3): l = q − p, l̄ = p × q."""
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q - p, cross(p, q)], axis=-1)


def side(lines: np.ndarray, rays: np.ndarray) -> np.ndarray:
    """side(L, Ξ) = l·ξ̄ + l̄·ξ for every pair: (M, 6) lines × (N, 6) rays → (N, M)."""
    return rays[:, 3:] @ lines[:, :3].T + rays[:, :3] @ lines[:, 3:].T


@numba.njit(cache=True, nogil=True)
def _monotone_chain(pts):  # pragma: no cover - compiled
    """Andrew's monotone chain on points sorted by (x, y): hull indices, counter-clockwise."""
    n = pts.shape[0]
    hull = np.empty(2 * n, np.int64)
    k = 0
    for sweep in range(2):
        start = k
        for step in range(n):
            i = step if sweep == 0 else n - 1 - step
            while k >= start + 2:
                o = pts[hull[k - 2]]
                a = pts[hull[k - 1]]
                b = pts[i]
                if (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) > 0.0:
                    break
                k -= 1
            hull[k] = i
            k += 1
        k -= 1  # the last point of each sweep starts the other
    return hull[:k]


def convex_hull_ccw(polygon: np.ndarray) -> np.ndarray:
    """Vertices (K, 2) of the convex hull of a 2D polygon, counter-clockwise (x right, y up);
    empty when the points are collinear or fewer than 3."""
    pts = np.asarray(polygon, dtype=np.float64)
    if len(pts) < 3:
        return np.empty((0, 2))
    pts = np.ascontiguousarray(pts[np.lexsort((pts[:, 1], pts[:, 0]))])
    hull = pts[_monotone_chain(pts)]
    return hull if len(hull) >= 3 else np.empty((0, 2))


@numba.njit(cache=True, nogil=True, inline="always")
def _inside(x, y, vx, vy):  # pragma: no cover - compiled
    """Even-odd crossing test of the point (x, y) against the polygon (vx, vy)."""
    c = False
    m = vx.shape[0]
    j = m - 1
    for k in range(m):
        yk = vy[k]
        yj = vy[j]
        if (yk > y) != (yj > y):
            if x < vx[k] + (y - yk) * (vx[j] - vx[k]) / (yj - yk):
                c = not c
        j = k
    return c


@numba.njit(cache=True, nogil=True)
def _even_odd(px, py, vx, vy):  # pragma: no cover - compiled
    inside = np.zeros(px.shape[0], np.bool_)
    for i in range(px.shape[0]):
        inside[i] = _inside(px[i], py[i], vx, vy)
    return inside


@numba.njit(cache=True, nogil=True)
def _rays_through_polygon(rays, sides, plane, vx, vy, hit, points):  # pragma: no cover - compiled
    """Per ray: side operator against every hull side (all negative ⇒ through the hull from the
    front), then the plane intersection and the even-odd test on the polygon."""
    n = rays.shape[0]
    m = sides.shape[0]
    for i in range(n):
        xi0, xi1, xi2 = rays[i, 0], rays[i, 1], rays[i, 2]
        xb0, xb1, xb2 = rays[i, 3], rays[i, 4], rays[i, 5]
        through = True
        for j in range(m):
            s = (
                sides[j, 0] * xb0 + sides[j, 1] * xb1 + sides[j, 2] * xb2
                + sides[j, 3] * xi0 + sides[j, 4] * xi1 + sides[j, 5] * xi2
            )
            if s >= 0.0:
                through = False
                break
        if not through:
            continue
        # a point of the ray: the foot of the perpendicular from the origin, ξ × ξ̄ / |ξ|²
        nn = xi0 * xi0 + xi1 * xi1 + xi2 * xi2
        o0 = (xi1 * xb2 - xi2 * xb1) / nn
        o1 = (xi2 * xb0 - xi0 * xb2) / nn
        o2 = (xi0 * xb1 - xi1 * xb0) / nn
        lam = -(plane[0] * o0 + plane[1] * o1 + plane[2] * o2 + plane[3]) / (
            plane[0] * xi0 + plane[1] * xi1 + plane[2] * xi2
        )
        x = o0 + lam * xi0
        y = o1 + lam * xi1
        if _inside(x, y, vx, vy):
            hit[i] = True
            points[i, 0] = x
            points[i, 1] = y


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) bool: which 2D points lie inside the simple (possibly non-convex) polygon (K, 2),
    by the even-odd crossing rule."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    poly = np.ascontiguousarray(polygon, dtype=np.float64)
    if len(pts) == 0 or len(poly) < 3:
        return np.zeros(len(pts), bool)
    return _even_odd(pts[:, 0].copy(), pts[:, 1].copy(), poly[:, 0].copy(), poly[:, 1].copy())


def rays_hitting_polygon(
    rays: np.ndarray, polygon_xy: np.ndarray, plane: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which rays hit a planar polygon from its front, and where.

    Args:
        rays: (N, 6) Plücker rays (ξ, ξ̄) in the polygon's frame (absolute frame, z up), each
            travelling along ξ from its origin (for the phosphene camera: its centre).
        polygon_xy: (K, 2) polygon vertices (x, y) in boundary order (either orientation).
        plane: (4,) the polygon's plane (u, u₀) in the same frame, u pointing to its front (up);
            the vertices are lifted onto it along z (the plane must not be vertical).

    Returns:
        ``hit`` (N,) bool and ``points`` (N, 2) the (x, y) where each hitting ray meets the plane
        (NaN for the others).

    Method (§4.1): side operator of every ray against the Plücker lines of the convex hull's sides
    (counter-clockwise seen from the front), all negative ⇒ the ray crosses the hull from the
    front; those rays are intersected with the plane and kept if the point is inside the
    non-convex polygon.
    """
    n_rays = len(rays)
    points = np.full((n_rays, 2), np.nan)
    hull = convex_hull_ccw(np.asarray(polygon_xy, dtype=np.float64))
    if len(hull) < 3 or n_rays == 0:
        return np.zeros(n_rays, bool), points
    u, u0 = plane[:3], plane[3]
    if abs(u[2]) < 1e-9:
        raise ValueError("the polygon's plane is vertical; lifting (x, y) onto it is undefined")
    if u[2] < 0:  # hull is counter-clockwise about +z; keep it so about the front normal
        hull = hull[::-1]
    z = -(u[0] * hull[:, 0] + u[1] * hull[:, 1] + u0) / u[2]
    vertices = np.column_stack([hull, z])
    sides = lines_through_points(vertices, np.roll(vertices, -1, axis=0))
    poly = np.asarray(polygon_xy, dtype=np.float64)
    hit = np.zeros(n_rays, bool)
    _rays_through_polygon(
        np.ascontiguousarray(rays, dtype=np.float64), sides, np.asarray(plane, dtype=np.float64),
        np.ascontiguousarray(poly[:, 0]), np.ascontiguousarray(poly[:, 1]), hit, points,
    )
    return hit, points
