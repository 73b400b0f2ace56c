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
they are at least ``noisy_inliers`` of the region (our addition to NCC-RANSAC) and the plane does
not (nearly) contain the region's mean viewing ray: the noise of such a region lies along its
rays, so a least-squares plane through a thin strip of it (a far floor seen at a grazing angle, a
side wall) contains the rays whatever the surface (the floor strip beyond a table fits a 25–35°
slope, a false flight of stairs); a plane within ``noisy_ray_deg`` of the mean ray is dropped.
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
    many patches; ``noisy_inliers``: the inlier share a low-confidence region needs;
    ``noisy_ray_deg``: the least angle (deg) between a low-confidence region's plane and its mean
    viewing ray.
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
    noisy_ray_deg: float = 10.0


@dataclass
class PlaneSegment:
    """One planar patch: ``plane`` (4,) [n, d] with n·X + d = 0 (camera frame, unit n towards the
    camera), ``pixels`` flat indices into the grid, ``points`` (M, 3) float64 camera-frame m."""

    plane: np.ndarray
    pixels: np.ndarray
    points: np.ndarray


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
def _coherent_inliers(pts, nrm, idx, m, plane, t0, t1, cos_t, mask, out):
    """Of the points ``idx[:m]``, those within the distance of ``plane`` whose normals agree with
    it: written to ``out`` (their count is returned) and marked in ``mask`` (flat)."""
    nx, ny, nz, d = plane[0], plane[1], plane[2], plane[3]
    k = 0
    for q in range(m):
        j = idx[q]
        dist = abs(nx * pts[j, 0] + ny * pts[j, 1] + nz * pts[j, 2] + d)
        if dist < t0 + t1 * pts[j, 2] and nx * nrm[j, 0] + ny * nrm[j, 1] + nz * nrm[j, 2] > cos_t:
            mask[j] = True
            out[k] = j
            k += 1
    return k


#: a least-squares fit uses at most this many of the points (a regular subsample).
FIT_POINTS = 4000


@numba.njit(cache=True, nogil=True)
def _fit_plane_kernel(pts, index, count, tx, ty, tz):
    """Least-squares plane [n, d] of the points ``pts[index[:count]]`` (a regular subsample of at
    most ``FIT_POINTS``), n oriented like (tx, ty, tz), or towards the camera when that is 0."""
    step = max(1, count // FIT_POINTS)
    m = 0
    c = np.zeros(3)
    for k in range(0, count, step):
        j = index[k]
        for a in range(3):
            c[a] += pts[j, a]
        m += 1
    c /= m
    cov = np.zeros((3, 3))
    for k in range(0, count, step):
        j = index[k]
        for a in range(3):
            for b in range(3):
                cov[a, b] += (pts[j, a] - c[a]) * (pts[j, b] - c[b])
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, 0].copy()
    if tx != 0.0 or ty != 0.0 or tz != 0.0:
        if n[0] * tx + n[1] * ty + n[2] * tz < 0:
            n = -n
    elif n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0:
        n = -n
    out = np.empty(4)
    out[:3] = n
    out[3] = -(n[0] * c[0] + n[1] * c[1] + n[2] * c[2])
    return out


@numba.njit(cache=True, nogil=True)
def _ncc_ransac(pts, nrm, free, h, w, t0, t1, cos_t, min_points, hypotheses, score_points, max_failures, max_planes, seed):
    """The NCC-RANSAC loop (see the module docstring) on flat points/normals (N, 3) and the mask
    ``free`` (N,) of the pixels with a normal (modified). Returns (label (N,) int32: the patch of
    each pixel or −1, planes (P, 4))."""
    np.random.seed(seed)
    n = free.size
    label = np.full(n, -1, np.int32)
    planes = np.zeros((n // max(min_points, 1) + 1, 4))
    idx = np.empty(n, np.int64)
    comp = np.full(n, -1, np.int32)
    queue = np.empty(n, np.int64)
    inl = np.empty(n, np.int64)
    mask = np.zeros(n, np.bool_)
    n_seg = 0
    failures = 0
    n_comp = 0
    m = 0
    for j in range(n):
        if free[j]:
            idx[m] = j
            m += 1
    while n_seg < max_planes and failures < max_failures:
        kept = 0  # idx[:m] ← the pixels still free, in raster order
        for q in range(m):
            if free[idx[q]]:
                idx[kept] = idx[q]
                kept += 1
        m = kept
        if m < min_points:
            break
        if m <= score_points:
            sub = idx[:m].copy()
        else:
            sub = idx[np.random.randint(0, m, score_points)]
        seeds = idx[np.random.randint(0, m, hypotheses)]
        best, score = _score(pts, nrm, sub, seeds, t0, t1, cos_t)
        if score * m / sub.size < 0.5 * min_points:  # no hypothesis can make a patch
            failures += 1
            continue
        plane = np.empty(4)
        for a in range(3):
            plane[a] = nrm[best, a]
        plane[3] = -(plane[0] * pts[best, 0] + plane[1] * pts[best, 1] + plane[2] * pts[best, 2])
        k = _coherent_inliers(pts, nrm, idx, m, plane, t0, t1, cos_t, mask, inl)
        if k >= 3:
            plane = _fit_plane_kernel(pts, inl, k, plane[0], plane[1], plane[2])
            for q in range(k):
                mask[inl[q]] = False
            k = _coherent_inliers(pts, nrm, idx, m, plane, t0, t1, cos_t, mask, inl)
        # 8-connected components of the coherent inliers; the large ones become patches
        found = False
        first = n_comp  # comp[p] >= first: p was reached in this round
        for s0 in range(k):
            start = inl[s0]
            if comp[start] >= first:
                continue
            comp[start] = n_comp
            head, tail = 0, 1
            queue[0] = start
            while head < tail:
                p = queue[head]
                head += 1
                v, u = p // w, p % w
                for dv in range(-1, 2):
                    for du in range(-1, 2):
                        vv, uu = v + dv, u + du
                        if vv < 0 or vv >= h or uu < 0 or uu >= w:
                            continue
                        q = vv * w + uu
                        if mask[q] and comp[q] < first:
                            comp[q] = n_comp
                            queue[tail] = q
                            tail += 1
            n_comp += 1
            if tail >= min_points:
                found = True
                pix = np.sort(queue[:tail])
                planes[n_seg] = _fit_plane_kernel(pts, pix, tail, plane[0], plane[1], plane[2])
                for t in range(tail):
                    label[pix[t]] = n_seg
                    free[pix[t]] = False
                n_seg += 1
        for q in range(k):
            mask[inl[q]] = False
            if not found:
                free[inl[q]] = False  # these points fit no patch of their own: drop them
        if not found:
            failures += 1
            continue
        failures = 0
    return label, planes[:n_seg]


def _fit_plane(points: np.ndarray, towards: np.ndarray | None = None) -> np.ndarray:
    """Least-squares plane [n, d] of (M, 3) points; n oriented like ``towards`` (or to the camera)."""
    t = np.zeros(3) if towards is None else np.asarray(towards, float)
    return _fit_plane_kernel(np.ascontiguousarray(points, dtype=np.float64), np.arange(len(points)), len(points), t[0], t[1], t[2])


def _group_pixels(label: np.ndarray, count: int) -> list[np.ndarray]:
    """Flat pixel indices (raster order) of each label 0…count−1."""
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(count + 1))
    return [order[bounds[k]:bounds[k + 1]] for k in range(count)]


def segment_planes(cloud: OrganisedCloud, params: NccRansacParams = NccRansacParams(), seed: int = 0) -> list[PlaneSegment]:
    """The planar patches P_1 … P_N of ``cloud``, largest first (see the module docstring)."""
    h, w = cloud.shape
    pts = np.ascontiguousarray(cloud.points.reshape(-1, 3))
    nrm = np.ascontiguousarray(cloud.normals.reshape(-1, 3))
    free = cloud.has_normal.reshape(-1).copy()
    cos_t = float(np.cos(np.radians(params.angle_deg)))
    label, planes = _ncc_ransac(pts, nrm, free, h, w, params.distance_m, params.distance_per_m, cos_t, params.min_points,
                                params.hypotheses, params.score_points, params.max_failures, params.max_planes, seed)
    segments = [PlaneSegment(planes[k], pix, pts[pix].astype(np.float64)) for k, pix in enumerate(_group_pixels(label, len(planes)))]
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
            plane = _fit_plane(p)
            ray = (p / np.linalg.norm(p, axis=1, keepdims=True)).mean(axis=0)
            if abs(plane[:3] @ ray) >= np.sin(np.radians(params.noisy_ray_deg)) * np.linalg.norm(ray):
                out.append(PlaneSegment(plane, keep, p))
    return out
