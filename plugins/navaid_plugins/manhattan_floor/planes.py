"""Dominant planes of the grid cloud: the floor, the Manhattan walls and other axis-aligned planes
(helmet paper §3.2 "rough candidates from the distribution of the normals" and §3.3, first
paragraph).

* :func:`rough_up`: the "up" normal cluster (rough candidate for z_Abs).
* :func:`fit_plane`: a plane n·X + d = 0 fitted in inverse-depth space, 1/z = a·x + b·y + c
  with (a, b, c) = −n/d (see :mod:`.cloud`: unbiased under depth noise along the rays), by
  weighted least squares with the weights 1/σ_w² of the depth noise model (numba, nogil),
  refitted on the points within the inlier distance; it also returns the covariance of the unit normal (rad², from the residuals), the
  precision that weighs the plane in the Manhattan optimisation.
* :func:`segment_planes`: the points whose local normal is within ``normal_tol_deg`` of a rough
  Manhattan axis (either sign) are split into planes by their offset along that axis (sorted; a
  new plane wherever two neighbours are more than ``gap_m`` apart); every group of at least
  ``min_points`` is fitted by :func:`fit_plane`. With the plane's normal fixed to the axis this is
  the exhaustive form of a RANSAC over the one remaining parameter (the offset), no sampling.
* :func:`choose_floor`: among the horizontal planes facing up, the floor is the lowest one, i.e.
  the plane U = (uᵀ, u₀)ᵀ with the largest u₀ (the camera's height above it). Choice where the
  paper is silent: a candidate needs at least ``min_support_ratio`` of the best candidate's
  support, and when a carried floor is known the candidate that agrees with it is preferred (so a
  stairway going down is not taken for the floor once the floor has been seen).
* :func:`walls_abs`: the vertical planes as absolute-frame walls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from navaid import WallPlane

__all__ = ["rough_up", "PlaneFit", "fit_plane", "segment_planes", "choose_floor", "walls_abs", "plane_inlier_mask"]


def _cluster_normals(normals: np.ndarray, tol: float, rng: np.random.Generator, count: int = 3) -> list[tuple[np.ndarray, int]]:
    """Up to ``count`` clusters (mean direction, size) of unit ``normals`` within ``tol`` rad,
    greedy: the largest first."""
    out = []
    remaining = normals
    cos_t = np.cos(tol)
    for _ in range(count):
        if len(remaining) < 10:
            break
        cands = remaining[rng.choice(len(remaining), size=min(48, len(remaining)), replace=False)]
        score = (remaining @ cands.T > cos_t).sum(axis=0)
        c = cands[int(np.argmax(score))]
        for _ in range(2):
            inl = remaining @ c > cos_t
            c = remaining[inl].mean(axis=0)
            c /= np.linalg.norm(c)
        inl = remaining @ c > cos_t
        out.append((c, int(inl.sum())))
        remaining = remaining[~inl]
    return out


def rough_up(normals: np.ndarray, reference: np.ndarray, prior_up: np.ndarray | None, rng: np.random.Generator) -> np.ndarray:
    """The up direction (unit, camera frame) from the planar ``normals`` (m, 3, facing the camera).

    With ``prior_up`` (carried z_Abs) the mean of the normals within 15° of it; otherwise the
    normal cluster (12°) nearest to ``reference`` (the accelerometer's up or the camera's −y)
    among those with ≥ 5 % of the normals and within 75° of it. Falls back to the prior or the
    reference."""
    if prior_up is not None:
        near = normals[normals @ prior_up > np.cos(np.deg2rad(15.0))]
        if len(near) >= 20:
            m = near.mean(axis=0)
            return m / np.linalg.norm(m)
        return prior_up
    sample = normals if len(normals) <= 4096 else normals[rng.choice(len(normals), 4096, replace=False)]
    clusters = [(c, n) for c, n in _cluster_normals(sample, np.deg2rad(12.0), rng) if n >= 0.05 * len(sample)]
    clusters = [(c, n) for c, n in clusters if c @ reference > np.cos(np.deg2rad(75.0))]
    if not clusters:
        return reference / np.linalg.norm(reference)
    return max(clusters, key=lambda cn: float(cn[0] @ reference))[0]


def _threshold(z: np.ndarray, base: float, quadratic: float) -> np.ndarray:
    """Inlier distance (m) for points at depth z: ``base`` + ``quadratic``·z² (depth noise grows
    with z²)."""
    return base + quadratic * z * z


def plane_inlier_mask(points: np.ndarray, plane: np.ndarray, base: float, quadratic: float) -> np.ndarray:
    """Points (n, 3) within the depth-dependent inlier distance of ``plane``."""
    return np.abs(points @ plane[:3] + plane[3]) < _threshold(points[:, 2], base, quadratic)


@dataclass
class PlaneFit:
    """A plane n·X + d = 0 in the camera frame: ``normal`` unit, facing the camera (d > 0, m);
    ``points`` (m, 3) its inlier points; ``tangents`` (2, 3) the eigenvectors of the normal's
    covariance across the normal and ``tangent_var`` (2,) their variances (rad², ascending); ``cos_incidence`` the
    mean |cos| of the angle between the viewing rays and the normal over its points (near 0:
    seen at grazing incidence)."""

    normal: np.ndarray
    d: float
    points: np.ndarray
    tangents: np.ndarray
    tangent_var: np.ndarray
    cos_incidence: float

    @property
    def plane(self) -> np.ndarray:
        return np.array([*self.normal, self.d])

    @property
    def support(self) -> int:
        return len(self.points)


@numba.njit(cache=True, nogil=True)
def _inverse3(H: np.ndarray) -> np.ndarray:
    """Inverse of a 3×3 matrix by its adjugate (NaN when singular)."""
    A = np.empty((3, 3))
    A[0, 0] = H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1]
    A[0, 1] = H[0, 2] * H[2, 1] - H[0, 1] * H[2, 2]
    A[0, 2] = H[0, 1] * H[1, 2] - H[0, 2] * H[1, 1]
    A[1, 0] = H[1, 2] * H[2, 0] - H[1, 0] * H[2, 2]
    A[1, 1] = H[0, 0] * H[2, 2] - H[0, 2] * H[2, 0]
    A[1, 2] = H[0, 2] * H[1, 0] - H[0, 0] * H[1, 2]
    A[2, 0] = H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]
    A[2, 1] = H[0, 1] * H[2, 0] - H[0, 0] * H[2, 1]
    A[2, 2] = H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]
    det = H[0, 0] * A[0, 0] + H[0, 1] * A[1, 0] + H[0, 2] * A[2, 0]
    if not det > 0.0:  # the normal matrices here are positive definite
        return np.full((3, 3), np.nan)
    return A / det


@numba.njit(cache=True, nogil=True)
def _plane_wls(points: np.ndarray, base: float, quadratic: float, iterations: int, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The inverse-depth weighted least squares of :func:`fit_plane`: p = (a, b, c) with
    1/z = p·(x, y, 1), the covariance of p (its normal matrix's inverse times the residual
    variance, in units of the inlier distance; inf when degenerate); ``keep`` (m,) is set to the
    inliers of the last fit. Each refit keeps the points within 3 RMS of the previous fit's
    residuals, and never more than the inlier distance."""
    m = points.shape[0]
    p = np.zeros(3)
    Hinv = np.zeros((3, 3))
    s2 = np.inf
    res = np.zeros(m)
    gate = 1.0  # residuals in units of the inlier distance
    for i in range(m):
        keep[i] = True
    for it in range(iterations + 1):
        H = np.zeros((3, 3))
        g = np.zeros(3)
        cnt = 0
        for i in range(m):
            if not keep[i]:
                continue
            z = points[i, 2]
            iz = 1.0 / z
            sw = z * z / (base + quadratic * z * z)
            w = sw * sw
            a0, a1 = points[i, 0] * iz, points[i, 1] * iz
            H[0, 0] += w * a0 * a0
            H[0, 1] += w * a0 * a1
            H[0, 2] += w * a0
            H[1, 1] += w * a1 * a1
            H[1, 2] += w * a1
            H[2, 2] += w
            g[0] += w * a0 * iz
            g[1] += w * a1 * iz
            g[2] += w * iz
            cnt += 1
        if cnt < 3:
            return p, Hinv, np.inf
        H[1, 0], H[2, 0], H[2, 1] = H[0, 1], H[0, 2], H[1, 2]
        Hinv = _inverse3(H)
        if not np.isfinite(Hinv[0, 0]):
            return p, Hinv, np.inf
        p = Hinv @ g
        ss = 0.0
        for i in range(m):
            z = points[i, 2]
            iz = 1.0 / z
            res[i] = (iz - p[0] * points[i, 0] * iz - p[1] * points[i, 1] * iz - p[2]) * z * z / (base + quadratic * z * z)
            if keep[i]:
                ss += res[i] * res[i]
        s2 = ss / max(cnt - 3, 1)
        if it < iterations:  # the next fit: the points within 3 RMS (at most the inlier distance)
            gate = min(gate, max(3.0 * np.sqrt(s2), 0.1))
            for i in range(m):
                keep[i] = abs(res[i]) < gate
    return p, Hinv * s2, s2


@numba.njit(cache=True, nogil=True)
def _fit_plane(points: np.ndarray, base: float, quadratic: float, iterations: int, keep: np.ndarray):
    """:func:`_plane_wls`, then the unit normal n = −p/‖p‖, d = 1/‖p‖, the normal's covariance
    J·cov(p)·Jᵀ with J = (I − n nᵀ)/‖p‖, its eigen-decomposition, the inlier count (0 when
    degenerate) and the inliers' mean |cos| of incidence."""
    p, covp, s2 = _plane_wls(points, base, quadratic, iterations, keep)
    norm = np.sqrt(p @ p)
    if not np.isfinite(s2) or norm <= 0.0:
        return np.zeros(3), 0.0, np.zeros((3, 3)), np.zeros(3), np.eye(3), 0, 0.0
    n = -p / norm
    J = (np.eye(3) - np.outer(n, n)) / norm
    cov = J @ covp @ J.T
    evals, evecs = np.linalg.eigh(cov)  # the smallest (≈ 0) along the normal
    cos_sum, cnt = 0.0, 0
    for i in range(points.shape[0]):
        if keep[i]:
            r = np.sqrt(points[i, 0] ** 2 + points[i, 1] ** 2 + points[i, 2] ** 2)
            cos_sum += abs(n[0] * points[i, 0] + n[1] * points[i, 1] + n[2] * points[i, 2]) / r
            cnt += 1
    return n, 1.0 / norm, cov, evals, evecs, cnt, cos_sum / max(cnt, 1)


def fit_plane(points: np.ndarray, base: float, quadratic: float, iterations: int = 3, min_points: int = 20) -> PlaneFit | None:
    """Weighted least-squares plane of ``points`` (m, 3) in inverse-depth space (module docstring):
    the inverse depth 1/z of a point has the noise σ_w = σ_z / z², with σ_z ∝ ``base`` +
    ``quadratic``·z² (the inlier distance), so each point weighs (z²/σ_z)²; the first fit uses all
    the points, each of the ``iterations`` refits those within 3 RMS (at most the inlier distance)
    of the previous fit. None with fewer than ``min_points`` inliers or a degenerate fit."""
    P = np.ascontiguousarray(points, dtype=np.float64)
    keep = np.empty(len(P), dtype=np.bool_)
    n, d, _, evals, evecs, count, cos_incidence = _fit_plane(P, base, quadratic, iterations, keep)
    if count < min_points:
        return None
    return PlaneFit(normal=n, d=d, points=P[keep], tangents=evecs[:, 1:].T.copy(),
                    tangent_var=np.maximum(evals[1:], 0.0), cos_incidence=float(cos_incidence))


@numba.njit(cache=True, nogil=True)
def _buckets(points: np.ndarray, normals: np.ndarray, axes: np.ndarray, cos_t: float) -> tuple[np.ndarray, np.ndarray]:
    """Per point: its bucket 2·k + (normal against axis k) when its normal is within acos(cos_t)
    of ±axis k, else −1; and its offset along that axis (m)."""
    m = points.shape[0]
    bucket = np.full(m, -1, dtype=np.int64)
    offset = np.zeros(m)
    for i in range(m):
        for k in range(3):
            c = normals[i, 0] * axes[0, k] + normals[i, 1] * axes[1, k] + normals[i, 2] * axes[2, k]
            if abs(c) > cos_t:
                bucket[i] = 2 * k + (1 if c < 0 else 0)
                offset[i] = points[i, 0] * axes[0, k] + points[i, 1] * axes[1, k] + points[i, 2] * axes[2, k]
                break
    return bucket, offset


@numba.njit(cache=True, nogil=True)
def _split(order: np.ndarray, bucket: np.ndarray, offset: np.ndarray, gap: float, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    """Walk the points in ``order`` (sorted by bucket, then offset) and cut wherever the bucket
    changes or the offset jumps by more than ``gap``: (starts, ends) into ``order`` of the runs of
    at least ``min_points``."""
    starts, ends = [], []
    lo = 0
    n = len(order)
    for i in range(1, n + 1):
        if i == n or bucket[order[i]] != bucket[order[i - 1]] or offset[order[i]] - offset[order[i - 1]] > gap:
            if i - lo >= min_points:
                starts.append(lo)
                ends.append(i)
            lo = i
    return np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64)


def segment_planes(
    points: np.ndarray,
    normals: np.ndarray,
    axes: np.ndarray,
    base: float,
    quadratic: float,
    normal_tol_deg: float = 15.0,
    gap_m: float = 0.08,
    min_points: int = 40,
) -> list[PlaneFit]:
    """Planes along the rough Manhattan ``axes`` (3×3, columns, camera frame) among the planar
    ``points`` with local ``normals`` (m, 3): see the module docstring."""
    bucket, offset = _buckets(points, normals, np.ascontiguousarray(axes), float(np.cos(np.deg2rad(normal_tol_deg))))
    inside = np.flatnonzero(bucket >= 0)
    order = inside[np.argsort(bucket[inside] * 1e4 + offset[inside])]  # offsets are ≪ 10 km
    starts, ends = _split(order, bucket, offset, float(gap_m), int(min_points))
    out = []
    for a, b in zip(starts, ends):
        fit = fit_plane(points[order[a:b]], base, quadratic, min_points=min_points)
        if fit is not None:
            out.append(fit)
    return out


def choose_floor(
    planes: list[PlaneFit],
    up: np.ndarray,
    carried: np.ndarray | None = None,
    min_support_ratio: float = 0.25,
    max_tilt_deg: float = 10.0,
) -> PlaneFit | None:
    """The floor among ``planes``: facing up (within ``max_tilt_deg`` of ``up``), see the module
    docstring; None when there is no such plane."""
    cands = [p for p in planes if p.normal @ up > np.cos(np.deg2rad(max_tilt_deg))]
    if not cands:
        return None
    top = max(p.support for p in cands)
    cands = [p for p in cands if p.support >= min_support_ratio * top]
    if carried is not None:
        agree = [p for p in cands if abs(p.d - carried[3]) < 0.15 and p.normal @ carried[:3] > np.cos(np.deg2rad(5.0))]
        if agree:
            return max(agree, key=lambda p: p.support)
    return max(cands, key=lambda p: p.d)


def walls_abs(planes: list[PlaneFit], R_abs_cam: np.ndarray, t_abs_cam: np.ndarray, axis_tol_deg: float = 10.0,
              max_points: int = 512) -> list[WallPlane]:
    """The vertical ``planes`` (normal within ``axis_tol_deg`` of the absolute ±x or ±y) as
    absolute-frame walls: the axis-aligned normal towards the side the plane was seen from, its
    offset the median of its points' coordinates, ``extent_m`` the horizontal spread of its points
    along the wall (from a regular subsample of about ``max_points`` of them)."""
    walls = []
    cos_t = np.cos(np.deg2rad(axis_tol_deg))
    for p in planes:
        n_abs = R_abs_cam @ p.normal
        a = int(np.argmax(np.abs(n_abs[:2])))
        if abs(n_abs[a]) < cos_t:
            continue
        sign = float(np.sign(n_abs[a]))
        pts = p.points[:: max(1, len(p.points) // max_points)] @ R_abs_cam.T + t_abs_cam
        n = np.zeros(3)
        n[a] = sign
        walls.append(WallPlane(plane_abs=np.array([*n, -sign * float(np.median(pts[:, a]))]), extent_m=float(np.ptp(pts[:, 1 - a]))))
    return walls
