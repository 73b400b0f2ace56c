"""The free-space polygon on the floor (helmet paper §3.3, steps (a)–(d), Fig. 2).

2D, in the absolute frame (x, y metres), around the camera's floor projection ``origin``:

(a) candidate vertices: the corners of the obstacles' bounding boxes and the intersection points
    of the boxes' edges; a vertex is visible when the segment from the origin to it crosses no box
    edge before it.
(b) a ray from the origin through each visible vertex either enters that vertex's box (the vertex
    is a boundary vertex) or grazes it, and is then extended to the next box edge or to the
    maximum range; the extension's end is a vertex with the same angle α.
(c) vertices outside the horizontal field of view are removed and the origin is added; the two
    FoV-edge rays (cast to the next box or the maximum range) bound the polygon.
(d) vertices are sorted clockwise by α (from the left FoV edge to the right one); vertices of equal
    α are ordered by which side of α their ray lies on, so the boundary runs near-to-far or
    far-to-near as the polygon requires.

Implementation: (a), (b) and (d) are realised by casting, for every candidate angle α, the three
rays α + ε, α and α − ε (ε = 1 µrad) to the nearest box edge or the maximum range: the visible
vertex is the hit of the ray at α, its extension the hit on the side where the ray passes the box,
and the clockwise order of (α + ε, α, α − ε) is the order (d) asks for. Where the paper joins two
vertices at the maximum range by a chord, we add a vertex every ``arc_step`` on the range circle
(so the polygon follows the circle of radius ``max_range``). Collinear and duplicate vertices are
dropped. The ray casting, the box-edge crossings and the vertex dropping are compiled loops
(:mod:`.kernels`).
"""

from __future__ import annotations

import numpy as np

from .kernels import ray_distances, segment_crossings, simplify_ring

__all__ = ["cast_rays", "free_space_polygon"]

_EPS_ANGLE = 1e-6


def _edges(boxes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Segment starts and ends (m, 2) of the edges of the (4, 2) ``boxes``."""
    if not boxes:
        return np.zeros((0, 2)), np.zeros((0, 2))
    c = np.stack(boxes)
    return c.reshape(-1, 2), np.roll(c, -1, axis=1).reshape(-1, 2)


def cast_rays(origin: np.ndarray, angles: np.ndarray, starts: np.ndarray, ends: np.ndarray, max_range: float) -> np.ndarray:
    """Distance (m) from ``origin`` along each ray at ``angles`` (rad) to the nearest segment
    (``starts``→``ends``), capped at ``max_range``."""
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    return ray_distances(np.asarray(origin, np.float64), directions, starts, ends, float(max_range))


def _inside_wedge(angles: np.ndarray, heading: float, half_fov: float) -> np.ndarray:
    rel = np.angle(np.exp(1j * (angles - heading)))
    return np.abs(rel) < half_fov


def free_space_polygon(
    origin: np.ndarray,
    heading: float,
    half_fov: float,
    boxes: list[np.ndarray],
    max_range: float = 10.0,
    arc_step: float = np.deg2rad(2.0),
    limit: np.ndarray | None = None,
) -> np.ndarray:
    """Free-space polygon (N, 2), absolute frame, boundary order: the origin first, then the
    vertices clockwise by angle from the left FoV edge (heading + half_fov) to the right one.

    ``boxes``: (4, 2) corner arrays of the obstacles' floor-projected bounding boxes (boxes that
    contain the origin are the caller's to remove); ``heading`` (rad) the camera's horizontal
    viewing direction; ``half_fov`` (rad) half its horizontal field of view. ``limit`` (2, 2), when
    given, is one more segment that bounds the polygon like a box edge (the far edge of the floor a
    depth sensor measures: ``free-space``'s ``sensed_depth_m``); its crossings with the box edges
    are step (a) vertices too."""
    origin = np.asarray(origin, dtype=np.float64)
    starts, ends = _edges(boxes)
    if limit is not None:
        starts, ends = np.vstack([starts, limit[:1]]), np.vstack([ends, limit[1:]])
    corners = np.concatenate(boxes) if boxes else np.zeros((0, 2))
    crossings = segment_crossings(starts, ends)  # step (a): intersections between boxes
    vertices = np.concatenate([corners, crossings])  # step (a) candidates
    rel = vertices - origin
    alphas = np.arctan2(rel[:, 1], rel[:, 0])
    alphas = alphas[_inside_wedge(alphas, heading, half_fov)]  # step (c)
    left, right = heading + half_fov, heading - half_fov
    n_arc = max(int(np.ceil(2 * half_fov / arc_step)), 1)
    arc = np.linspace(left, right, n_arc + 1)[1:-1]
    # express every angle relative to the left FoV edge so "clockwise" is increasing offset
    offsets = np.mod(left - np.concatenate([alphas, arc]), 2 * np.pi)
    offsets = np.unique(offsets[(offsets > _EPS_ANGLE) & (offsets < 2 * half_fov - _EPS_ANGLE)])
    # each critical angle: rays at α + ε, α, α − ε (clockwise order); arc samples need one ray but
    # three do no harm; FoV edges: one ray each, on the inner side
    triple = np.stack([offsets - _EPS_ANGLE, offsets, offsets + _EPS_ANGLE], axis=1).ravel()
    all_offsets = np.concatenate([[0.0], triple, [2 * half_fov]])
    angles = left - all_offsets
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    ring = origin + ray_distances(origin, directions, starts, ends, float(max_range))[:, None] * directions
    return simplify_ring(np.concatenate([origin[None, :], ring]), 1e-4, 64)  # collinear and duplicate vertices dropped
