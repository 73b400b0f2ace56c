"""The Low Level Features (LLF): the 9 inter-plane relationships (IPRs) of every pair of patches as
N×N matrices (Ye et al. 2016 §V-B). Element (i, j) describes P_i with reference to P_j.

1. ``plane_distance``: the minimum distance between the points of P_i and of P_j (m; from every
   second of the patches' boundary samples, where the minimum of two disjoint planar regions lies;
   exact up to ``EXACT_DISTANCE_M``, beyond that the distance of their bounding boxes, a lower bound);
2. ``plane_angle``: the angle between the planes (rad, 0…π/2);
3. ``parallel_distance`` l_i^j: the mean of the distance from P_i's centroid to P_j's plane and
   from P_j's centroid to P_i's plane (m);
4. ``projection_overlap_rate``: the area of P_i projected onto P_j's plane that overlaps P_j,
   over P_j's area (convex hulls in P_j's plane; computed for parallel pairs, 0 otherwise);
5. ``projection_distance``: the minimum distance from the points of P_i to P_j's plane (m);
6. ``is_parallel``: plane-angle below ``PARALLEL_RAD``;
7. ``is_perpendicular``: plane-angle above π/2 − ``PARALLEL_RAD``;
8. ``is_coplanar``: parallel and parallel-distance below ``COPLANAR_M``;
9. ``is_adjacent``: plane-distance below ``ADJACENT_M``.

The thresholds absorb the range noise (the paper: "threshold values are used ... details are
omitted"); the values here are this implementation's choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from .patches import Patch, plane_basis

__all__ = ["LLF", "compute_llf", "PARALLEL_RAD", "COPLANAR_M", "ADJACENT_M", "EXACT_DISTANCE_M"]

PARALLEL_RAD = np.radians(12.0)
COPLANAR_M = 0.06
ADJACENT_M = 0.12
EXACT_DISTANCE_M = 2.5


@dataclass
class LLF:
    """The 9 LLF matrices (N×N) of N patches (see the module docstring)."""

    plane_distance: np.ndarray
    plane_angle: np.ndarray
    parallel_distance: np.ndarray
    projection_overlap_rate: np.ndarray
    projection_distance: np.ndarray
    is_parallel: np.ndarray
    is_perpendicular: np.ndarray
    is_coplanar: np.ndarray
    is_adjacent: np.ndarray


@numba.njit(cache=True, nogil=True)
def _min_distances(samples, starts, lo, hi, exact):
    """Symmetric N×N minimum point-to-point distances of the concatenated ``samples`` (patch i
    owns rows starts[i]:starts[i+1]); pairs whose boxes are farther than ``exact`` get the box
    distance."""
    n = starts.size - 1
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            g = 0.0
            for a in range(3):
                gap = max(lo[j, a] - hi[i, a], lo[i, a] - hi[j, a], 0.0)
                g += gap * gap
            if g > exact * exact:
                best = np.sqrt(g)
            else:
                best2 = 1e30
                for p in range(starts[i], starts[i + 1]):
                    for q in range(starts[j], starts[j + 1]):
                        dx = samples[p, 0] - samples[q, 0]
                        dy = samples[p, 1] - samples[q, 1]
                        dz = samples[p, 2] - samples[q, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < best2:
                            best2 = d2
                best = np.sqrt(best2)
            out[i, j] = best
            out[j, i] = best
    return out


def _hull(points2d: np.ndarray) -> np.ndarray:
    return cv2.convexHull(points2d.astype(np.float32))


def _overlap_rate(pi: Patch, pj: Patch) -> float:
    basis = plane_basis(pj.normal)
    hj = _hull(pj.sample @ basis.T)
    area_j = cv2.contourArea(hj)
    if area_j <= 1e-9:
        return 0.0
    hi = _hull(pi.sample @ basis.T)
    inter, _ = cv2.intersectConvexConvex(hi, hj)
    return float(inter / area_j)


def compute_llf(patches: list[Patch]) -> LLF:
    """The 9 LLF matrices of ``patches``."""
    n = len(patches)
    if n == 0:
        z = np.zeros((0, 0))
        return LLF(z, z, z, z, z, z.astype(bool), z.astype(bool), z.astype(bool), z.astype(bool))
    normals = np.array([p.normal for p in patches])
    offsets = np.array([p.offset for p in patches])
    centroids = np.array([p.centroid for p in patches])
    samples = np.concatenate([p.sample for p in patches])
    starts = np.concatenate([[0], np.cumsum([len(p.sample) for p in patches])]).astype(np.int64)
    lo = np.array([p.sample.min(axis=0) for p in patches])  # the boundary holds a planar region's extremes
    hi = np.array([p.sample.max(axis=0) for p in patches])
    # every second boundary sample (≤ 80 per patch) for the O(N²·S²) minimum distances
    half = [p.sample[::2] for p in patches]
    half_starts = np.concatenate([[0], np.cumsum([len(h) for h in half])]).astype(np.int64)
    plane_distance = _min_distances(np.concatenate(half), half_starts, lo, hi, EXACT_DISTANCE_M)
    plane_angle = np.arccos(np.clip(np.abs(normals @ normals.T), 0.0, 1.0))
    to_plane = np.abs(centroids @ normals.T + offsets[None, :])  # [i, j]: centroid i to plane j
    parallel_distance = 0.5 * (to_plane + to_plane.T)
    # [i, j]: min over P_i's samples of |n_j·x + d_j| (the minimum of a linear function over a
    # planar region lies on its boundary, which the samples are)
    projection_distance = np.minimum.reduceat(np.abs(samples @ normals.T + offsets[None, :]), starts[:-1], axis=0)
    is_parallel = plane_angle < PARALLEL_RAD
    is_perpendicular = plane_angle > np.pi / 2 - PARALLEL_RAD
    is_coplanar = is_parallel & (parallel_distance < COPLANAR_M)
    is_adjacent = plane_distance < ADJACENT_M
    np.fill_diagonal(is_adjacent, False)
    overlap = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j and is_parallel[i, j]:
                overlap[i, j] = _overlap_rate(patches[i], patches[j])
    return LLF(plane_distance, plane_angle, parallel_distance, overlap, projection_distance,
               is_parallel, is_perpendicular, is_coplanar, is_adjacent)
