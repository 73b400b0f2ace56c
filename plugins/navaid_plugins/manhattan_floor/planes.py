"""Dominant planes of the grid cloud: the floor, the Manhattan walls and other axis-aligned planes
(helmet paper §3.2 "rough candidates from the distribution of the normals" and §3.3, first
paragraph).

* :func:`rough_up`: the "up" normal cluster (rough candidate for z_Abs).
* :func:`fit_plane`: a plane n·X + d = 0 fitted in inverse-depth space, 1/z = a·x + b·y + c
  with (a, b, c) = −n/d (see :mod:`.cloud`: unbiased under depth noise along the rays), by
  weighted least squares with the weights 1/σ_w² of the depth noise model, iterated with a 3σ
  residual gate; it also returns the covariance of the unit normal (rad², from the residuals), the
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
    ``cov`` (3, 3) covariance of the unit normal (rad², rank 2: in the plane ⟂ normal);
    ``points`` (m, 3) its inlier points; ``axis`` the rough Manhattan axis (0, 1, 2) it was found
    along."""

    normal: np.ndarray
    d: float
    cov: np.ndarray
    points: np.ndarray
    axis: int

    @property
    def plane(self) -> np.ndarray:
        return np.array([*self.normal, self.d])

    @property
    def support(self) -> int:
        return len(self.points)


def fit_plane(points: np.ndarray, base: float, quadratic: float, axis: int = -1, iterations: int = 3,
              min_points: int = 20) -> PlaneFit | None:
    """Weighted least-squares plane of ``points`` (m, 3) in inverse-depth space (module docstring):
    the inverse depth 1/z of a point has the noise σ_w = σ_z / z², with σ_z ∝ ``base`` +
    ``quadratic``·z² (the inlier distance), so each point weighs (z²/σ_z)²; after each fit the
    points beyond 3 robust standard deviations (1.4826·MAD of the weighted residuals) are dropped.
    None with fewer than ``min_points`` inliers or a degenerate fit."""
    z = points[:, 2]
    iz = 1.0 / z
    A = np.stack([points[:, 0] * iz, points[:, 1] * iz, np.ones(len(z))], axis=1)
    sw = z * z / _threshold(z, base, quadratic)  # √weight
    keep = np.ones(len(z), dtype=bool)
    for it in range(iterations + 1):
        if keep.sum() < min_points:
            return None
        Aw = A[keep] * sw[keep, None]
        H = Aw.T @ Aw
        try:
            p = np.linalg.solve(H, Aw.T @ (iz[keep] * sw[keep]))
        except np.linalg.LinAlgError:
            return None
        r = (iz - A @ p) * sw
        if it < iterations:
            s = 1.4826 * float(np.median(np.abs(r[keep])))
            keep = np.abs(r) < 3.0 * max(s, 1e-12)
    rk = r[keep]
    s2 = float(rk @ rk) / max(int(keep.sum()) - 3, 1)
    norm = float(np.linalg.norm(p))
    if norm <= 0.0:
        return None
    n = -p / norm
    J = (np.eye(3) - np.outer(n, n)) / norm
    cov = J @ (s2 * np.linalg.inv(H)) @ J.T
    return PlaneFit(normal=n, d=1.0 / norm, cov=cov, points=points[keep], axis=axis)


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
    out = []
    cos_t = np.cos(np.deg2rad(normal_tol_deg))
    proj = normals @ axes  # (m, 3)
    for k in range(3):
        for sign in (1.0, -1.0):
            sel = np.flatnonzero(sign * proj[:, k] > cos_t)
            if len(sel) < min_points:
                continue
            offset = points[sel] @ axes[:, k]
            order = np.argsort(offset)
            breaks = np.flatnonzero(np.diff(offset[order]) > gap_m) + 1
            for group in np.split(order, breaks):
                if len(group) < min_points:
                    continue
                fit = fit_plane(points[sel[group]], base, quadratic, axis=k, min_points=min_points)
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


def walls_abs(planes: list[PlaneFit], R_abs_cam: np.ndarray, t_abs_cam: np.ndarray, axis_tol_deg: float = 10.0) -> list[WallPlane]:
    """The vertical ``planes`` (normal within ``axis_tol_deg`` of the absolute ±x or ±y) as
    absolute-frame walls: the axis-aligned normal towards the side the plane was seen from, its
    offset the median of its points' coordinates, ``extent_m`` the horizontal spread of its points
    along the wall."""
    walls = []
    cos_t = np.cos(np.deg2rad(axis_tol_deg))
    for p in planes:
        n_abs = R_abs_cam @ p.normal
        a = int(np.argmax(np.abs(n_abs[:2])))
        if abs(n_abs[a]) < cos_t:
            continue
        sign = float(np.sign(n_abs[a]))
        pts = p.points @ R_abs_cam.T + t_abs_cam
        n = np.zeros(3)
        n[a] = sign
        walls.append(WallPlane(plane_abs=np.array([*n, -sign * float(np.median(pts[:, a]))]), extent_m=float(np.ptp(pts[:, 1 - a]))))
    return walls
