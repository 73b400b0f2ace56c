"""Obstacle points, their grouping into planes and clusters, and their floor-projected boxes
(helmet paper §3.3, second paragraph).

* :func:`voxel_downsample`: the voxel-grid filter (centroid of the points in each voxel).
* :func:`classify_heights`: floor / obstacle (above the floor, or below it: a drop) / out of reach
  (higher than the head plus a margin) from the height above the floor plane.
* :func:`group_obstacles`: planes first, then Euclidean clusters of the rest. The plane step is a
  RANSAC for planes restricted to the vertical Manhattan planes x = c and y = c of the absolute
  frame (the hypotheses are the occupied voxel layers, scored by the point count of the layer and
  its two neighbours, which is an exhaustive RANSAC over the one free parameter); the plane sits at
  the median coordinate of those points, its inliers are the points within ``plane_inlier_m`` of it,
  split into connected pieces. Euclidean cluster extraction joins voxels that touch (26-neighbourhood on the voxel grid,
  i.e. a distance tolerance of one voxel); scipy's ``ndimage.label`` does the joining. A cluster is
  kept when the connected piece of the whole obstacle set it belongs to has at least
  ``min_cluster_points`` voxels (isolated specks are noise; the voxels between two planes at a
  corner are not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["voxel_downsample", "classify_heights", "Group", "group_obstacles"]


def voxel_downsample(points: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (m, 3) of the points (n, 3) falling in each cubic voxel of edge ``size`` (m), and
    the voxel index (n,) of every point."""
    if len(points) == 0:
        return points, np.zeros(0, dtype=np.int64)
    keys = np.floor(points / size).astype(np.int64)
    keys -= keys.min(axis=0)
    dims = keys.max(axis=0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    order = np.argsort(flat, kind="stable")
    flat = flat[order]
    starts = np.flatnonzero(np.r_[True, flat[1:] != flat[:-1]])
    counts = np.diff(np.r_[starts, len(flat)])
    sums = np.add.reduceat(points[order], starts, axis=0)
    voxel_of = np.empty(len(points), dtype=np.int64)
    voxel_of[order] = np.repeat(np.arange(len(starts)), counts)
    return sums / counts[:, None], voxel_of


def classify_heights(
    heights: np.ndarray, depth: np.ndarray, reach: float, floor_tol_m: float, tol_z2: float
) -> tuple[np.ndarray, np.ndarray]:
    """(floor, obstacle) masks from the height above the floor (m) of each point.

    A point is floor when |height| ≤ ``floor_tol_m`` + ``tol_z2``·depth²; above that (or below
    minus it) it is an obstacle, unless it is higher than ``reach`` (m above the floor: the head
    plus a margin; higher points are out of reach)."""
    tol = floor_tol_m + tol_z2 * depth * depth
    floor = np.abs(heights) <= tol
    obstacle = ~floor & (heights <= reach)
    return floor, obstacle


@dataclass
class Group:
    """One obstacle group: ``indices`` into the obstacle points; ``plane_axis`` 0/1 when it is a
    piece of a vertical Manhattan plane x = c / y = c, None for a Euclidean cluster."""

    indices: np.ndarray
    plane_axis: int | None = None


def _components(cells: np.ndarray, structure: np.ndarray) -> np.ndarray:
    """Connected-component label (0-based) of each integer cell (n, k) on its bounding grid."""
    lo = cells.min(axis=0)
    c = cells - lo
    grid = np.zeros(tuple(c.max(axis=0) + 1), dtype=bool)
    grid[tuple(c.T)] = True
    labels, _ = ndimage.label(grid, structure=structure)
    return labels[tuple(c.T)] - 1


def group_obstacles(
    points_abs: np.ndarray,
    voxel: float,
    min_plane_points: int = 25,
    min_plane_length_m: float = 0.6,
    min_cluster_points: int = 3,
    max_planes: int = 8,
    plane_inlier_m: float = 0.06,
) -> list[Group]:
    """Groups of the obstacle voxel centroids ``points_abs`` (n, 3, absolute frame)."""
    n = len(points_abs)
    if n == 0:
        return []
    cells = np.floor(points_abs / voxel).astype(np.int64)
    # the size filter applies to the connected pieces of the whole obstacle set, so that the few
    # voxels left between two planes at a corner stay (they are part of a large structure)
    whole = _components(cells, np.ones((3, 3, 3), bool))
    whole_size = np.bincount(whole)[whole]
    free = np.ones(n, dtype=bool)
    groups: list[Group] = []
    for _ in range(max_planes):
        best = None
        for axis in (0, 1):
            layer = cells[free, axis]
            if len(layer) == 0:
                continue
            # a plane spans one layer and its neighbours (noise): score over 3 layers
            base = layer.min()
            score = np.convolve(np.bincount(layer - base), np.ones(3), mode="same")
            k = int(np.argmax(score))
            if best is None or score[k] > best[0]:
                best = (score[k], axis, k + base)
        if best is None or best[0] < min_plane_points:
            break
        _, axis, c = best
        layer = free & (np.abs(cells[:, axis] - c) <= 1)
        surface = float(np.median(points_abs[layer, axis]))
        idx = np.flatnonzero(free & (np.abs(points_abs[:, axis] - surface) <= plane_inlier_m))
        if len(idx) < min_plane_points:
            break
        # split the plane into connected pieces along its two in-plane axes
        other = 1 - axis
        pieces = _components(cells[idx][:, [other, 2]], np.ones((3, 3), bool))
        accepted = False
        for p in np.unique(pieces):
            members = idx[pieces == p]
            extent = np.ptp(points_abs[members, other]) + voxel
            if len(members) >= min_plane_points and extent >= min_plane_length_m:
                groups.append(Group(members, plane_axis=axis))
                free[members] = False
                accepted = True
        if not accepted:
            break
    rest = np.flatnonzero(free)
    if len(rest):
        labels = _components(cells[rest], np.ones((3, 3, 3), bool))
        for lab in np.unique(labels):
            members = rest[labels == lab]
            if whole_size[members[0]] >= min_cluster_points:
                groups.append(Group(members))
    return groups
