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
  i.e. a distance tolerance of one voxel); a union-find does the joining (:func:`.kernels.label_cells`). A cluster is
  kept when the connected piece of the whole obstacle set it belongs to has at least
  ``min_cluster_points`` voxels (isolated specks are noise; the voxels between two planes at a
  corner are not).
"""

from __future__ import annotations

import numpy as np

from .kernels import group_voxels, voxel_centroids

__all__ = ["voxel_downsample", "classify_heights", "group_obstacles"]


def voxel_downsample(points: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (m, 3) of the points (n, 3) falling in each cubic voxel of edge ``size`` (m), and
    the voxel index (n,) of every point (:func:`.kernels.voxel_centroids`)."""
    if len(points) == 0:
        return points, np.zeros(0, dtype=np.int64)
    return voxel_centroids(np.ascontiguousarray(points, np.float64), float(size))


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


def group_obstacles(
    points_abs: np.ndarray,
    voxel: float,
    min_plane_points: int = 25,
    min_plane_length_m: float = 0.6,
    min_cluster_points: int = 3,
    max_planes: int = 8,
    plane_inlier_m: float = 0.06,
) -> tuple[np.ndarray, np.ndarray]:
    """Groups of the obstacle voxel centroids ``points_abs`` (n, 3, absolute frame): the group of
    each voxel (n,; −1 for none: a speck) and the plane axis of each group (0 / 1: a piece of a
    vertical plane x = c / y = c; −1: a Euclidean cluster), planes first (in the order found),
    then clusters. A plane is accepted when it has ``min_plane_points`` voxels within
    ``plane_inlier_m`` (m) and spans ``min_plane_length_m`` (m); at most ``max_planes`` planes.
    The loop runs compiled (:func:`.kernels.group_voxels`)."""
    points_abs = np.ascontiguousarray(points_abs, np.float64)
    if len(points_abs) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cells = np.floor(points_abs / voxel).astype(np.int64)
    return group_voxels(points_abs, cells, float(voxel), min_plane_points, float(min_plane_length_m), min_cluster_points,
                        max_planes, float(plane_inlier_m))
