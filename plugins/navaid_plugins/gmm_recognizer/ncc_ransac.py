"""NCC-RANSAC plane segmentation on an organised cloud (Qian & Ye, IEEE T-Cybern 2014; CRC paper
ref [20]).

Plain RANSAC takes every point near a plane as an inlier, so it merges the treads of a stairway
seen at a slant with the risers they cross, and joins coplanar surfaces that do not touch (the two
jambs of a doorway). NCC-RANSAC adds a *normal-coherence check* (NCC): an inlier must lie within
``distance_m`` of the plane (growing with range) *and* have a normal within ``angle_deg`` of the
plane's normal; the coherent inliers are then split into connected components on the organised
grid (8-connected) and each large enough component becomes its own planar patch P_i, refitted by
least squares. Planes are extracted one at a time from the points not yet assigned, until
``max_failures`` hypotheses in a row give no patch or too few points are left.

Choices where the paper is silent: a hypothesis is a seed pixel's tangent plane (its point and
grid normal, see :mod:`.cloud`) rather than three random points — one sample instead of three,
so far fewer hypotheses; a hypothesis is scored on a fixed random subset of the unassigned
points; the random generator is seeded per call, so offline runs are deterministic.

Dark surfaces (a monitor's black screen) return so little light to a ToF camera that their range
noise (decimetres) defeats any normal; after NCC-RANSAC, every connected region of unassigned
low-confidence pixels (``cloud.noisy``) of at least ``min_points`` is fitted by a robust least-squares
plane (two rounds rejecting residuals beyond 2.5 × 1.48 × MAD); its inliers become a patch when
they are at least ``noisy_inliers`` of the region (our addition to NCC-RANSAC).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from .cloud import OrganisedCloud

__all__ = ["NccRansacParams", "PlaneSegment", "segment_planes"]


@dataclass(frozen=True)
class NccRansacParams:
    """Thresholds of NCC-RANSAC.

    ``distance_m`` + ``distance_per_m`` × z: the inlier distance to the plane (m);
    ``angle_deg``: the normal-coherence angle; ``min_points``: the smallest patch (grid pixels);
    ``hypotheses``: seeds tried per extracted plane; ``score_points``: size of the scoring subset;
    ``max_failures``: fruitless hypotheses in a row before stopping; ``max_planes``: at most this
    many patches; ``noisy_inliers``: the inlier share a low-confidence region needs.
    """

    distance_m: float = 0.015
    distance_per_m: float = 0.008
    angle_deg: float = 20.0
    min_points: int = 60
    hypotheses: int = 24
    score_points: int = 2500
    max_failures: int = 4
    max_planes: int = 40
    noisy_inliers: float = 0.6


@dataclass
class PlaneSegment:
    """One planar patch: ``plane`` (4,) [n, d] with n·X + d = 0 (camera frame, unit n towards the
    camera), ``pixels`` flat indices into the grid, ``points`` (M, 3) float64 camera-frame m."""

    plane: np.ndarray
    pixels: np.ndarray
    points: np.ndarray


@numba.njit(cache=True)
def _score(pts, nrm, sub, seeds, t0, t1, cos_t):
    """For each seed: how many of the points ``sub`` are coherent inliers of its tangent plane."""
    best = -1
    best_count = -1
    for s in range(seeds.size):
        i = seeds[s]
        nx, ny, nz = nrm[i, 0], nrm[i, 1], nrm[i, 2]
        d = -(nx * pts[i, 0] + ny * pts[i, 1] + nz * pts[i, 2])
        count = 0
        for q in range(sub.size):
            j = sub[q]
            dist = abs(nx * pts[j, 0] + ny * pts[j, 1] + nz * pts[j, 2] + d)
            if dist < t0 + t1 * pts[j, 2] and nx * nrm[j, 0] + ny * nrm[j, 1] + nz * nrm[j, 2] > cos_t:
                count += 1
        if count > best_count:
            best_count = count
            best = i
    return best, best_count


@numba.njit(cache=True)
def _coherent_inliers(pts, nrm, free, plane, t0, t1, cos_t):
    """Mask (flat) of free points within the distance of ``plane`` whose normals agree with it."""
    out = np.zeros(free.size, np.uint8)
    nx, ny, nz, d = plane[0], plane[1], plane[2], plane[3]
    for j in range(free.size):
        if not free[j]:
            continue
        dist = abs(nx * pts[j, 0] + ny * pts[j, 1] + nz * pts[j, 2] + d)
        if dist < t0 + t1 * pts[j, 2] and nx * nrm[j, 0] + ny * nrm[j, 1] + nz * nrm[j, 2] > cos_t:
            out[j] = 1
    return out


#: a least-squares fit uses at most this many of the points (a regular subsample).
FIT_POINTS = 4000


def _fit_plane(points: np.ndarray, towards: np.ndarray | None = None) -> np.ndarray:
    """Least-squares plane [n, d] of (M, 3) points; n oriented like ``towards`` (or to the camera)."""
    points = points[:: max(1, len(points) // FIT_POINTS)]
    c = points.mean(axis=0)
    q = points - c
    _, vecs = np.linalg.eigh(q.T @ q)  # 3×3: cheap
    n = vecs[:, 0]
    if towards is not None:
        if n @ towards < 0:
            n = -n
    elif n @ c > 0:
        n = -n
    return np.array([*n, -n @ c])


def segment_planes(cloud: OrganisedCloud, params: NccRansacParams = NccRansacParams(), seed: int = 0) -> list[PlaneSegment]:
    """The planar patches P_1 … P_N of ``cloud``, largest first (see the module docstring)."""
    h, w = cloud.shape
    pts = cloud.points.reshape(-1, 3)
    nrm = cloud.normals.reshape(-1, 3)
    free = cloud.has_normal.reshape(-1).copy()
    rng = np.random.default_rng(seed)
    cos_t = float(np.cos(np.radians(params.angle_deg)))
    t0, t1 = params.distance_m, params.distance_per_m
    segments: list[PlaneSegment] = []
    failures = 0
    while len(segments) < params.max_planes and failures < params.max_failures:
        idx = np.flatnonzero(free)
        if idx.size < params.min_points:
            break
        sub = idx if idx.size <= params.score_points else idx[rng.integers(0, idx.size, params.score_points)]
        seeds = idx[rng.integers(0, idx.size, params.hypotheses)]
        best, score = _score(pts, nrm, sub, seeds, t0, t1, cos_t)
        if score * idx.size / sub.size < 0.5 * params.min_points:  # no hypothesis can make a patch
            failures += 1
            continue
        n = nrm[best].astype(np.float64)
        plane = np.array([*n, -n @ pts[best]])
        mask = _coherent_inliers(pts, nrm, free, plane, t0, t1, cos_t)
        inliers = np.flatnonzero(mask)
        if inliers.size >= 3:
            plane = _fit_plane(pts[inliers].astype(np.float64), plane[:3])
            mask = _coherent_inliers(pts, nrm, free, plane, t0, t1, cos_t)
        count, comp, stats, _ = cv2.connectedComponentsWithStats(mask.reshape(h, w), connectivity=8)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= params.min_points) + 1
        if big.size == 0:
            failures += 1
            free[mask.astype(bool)] = False  # these points fit no patch of their own: drop them
            continue
        failures = 0
        flat = comp.reshape(-1)
        for c in big:
            pix = np.flatnonzero(flat == c)
            p = pts[pix].astype(np.float64)
            segments.append(PlaneSegment(_fit_plane(p, plane[:3]), pix, p))
            free[pix] = False
    segments += _noisy_regions(cloud, _unassigned(cloud, segments), params)
    segments.sort(key=lambda s: -s.pixels.size)
    return segments


def _unassigned(cloud: OrganisedCloud, segments: list[PlaneSegment]) -> np.ndarray:
    """Flat mask of the valid grid pixels that no segment holds."""
    free = cloud.valid.reshape(-1).copy()
    for s in segments:
        free[s.pixels] = False
    return free


def _noisy_regions(cloud: OrganisedCloud, free: np.ndarray, params: NccRansacParams) -> list[PlaneSegment]:
    h, w = cloud.shape
    mask = (cloud.noisy.reshape(-1) & free).astype(np.uint8).reshape(h, w)
    count, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    pts = cloud.points.reshape(-1, 3)
    out = []
    for c in range(1, count):
        if stats[c, cv2.CC_STAT_AREA] < params.min_points:
            continue
        region = np.flatnonzero(comp.reshape(-1) == c)
        keep = region
        for _ in range(2):
            plane = _fit_plane(pts[keep].astype(np.float64))
            res = np.abs(pts[region] @ plane[:3] + plane[3])
            mad = 1.4826 * np.median(res[np.isin(region, keep)])
            keep = region[res <= 2.5 * max(mad, 0.01)]
            if keep.size < 3:
                break
        if keep.size >= max(params.min_points, params.noisy_inliers * region.size):
            p = pts[keep].astype(np.float64)
            out.append(PlaneSegment(_fit_plane(p), keep, p))
    return out
