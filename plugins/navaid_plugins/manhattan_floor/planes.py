"""Floor and wall planes from the grid cloud (helmet paper §3.3, first paragraph).

* :func:`rough_up`: the "up" normal cluster (rough candidate for z_Abs).
* :func:`fit_floor`: PCA normals near z_Abs select candidate points; a RANSAC for planes runs on
  them, extracting planes one after the other; among the candidates the floor is the one with the
  largest u₀ (the plane U = (uᵀ, u₀)ᵀ with unit u pointing up, u₀ the camera's height above it),
  i.e. the lowest. Choice where the paper is silent: a candidate needs at least
  ``min_support_ratio`` of the best candidate's support, and when a carried floor is known the
  candidate that agrees with it is preferred (so a stairway going down is not taken for the floor
  once the floor has been seen); a weaker candidate closer than ``min_separation_m`` to a stronger
  one is the noise of the same surface, not a lower plane.
* :func:`find_walls`: vertical planes aligned with the absolute x or y axis (1D clustering of the
  points' absolute coordinate along the wall normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navaid import WallPlane

__all__ = ["rough_up", "FloorFit", "fit_floor", "find_walls", "plane_inlier_mask"]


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
    clusters = [(c, n) for c, n in _cluster_normals(normals, np.deg2rad(12.0), rng) if n >= 0.05 * len(normals)]
    clusters = [(c, n) for c, n in clusters if c @ reference > np.cos(np.deg2rad(75.0))]
    if not clusters:
        return reference / np.linalg.norm(reference)
    return max(clusters, key=lambda cn: float(cn[0] @ reference))[0]


@dataclass
class FloorFit:
    """``plane_camera`` [a, b, c, d] (n·X + d = 0, unit n up, d = camera height in m);
    ``inlier_ratio`` fraction of the valid points within the inlier distance."""

    plane_camera: np.ndarray
    inlier_ratio: float


def _threshold(z: np.ndarray, base: float, quadratic: float) -> np.ndarray:
    """Inlier distance (m) for points at depth z: ``base`` + ``quadratic``·z² (depth noise grows
    with z²)."""
    return base + quadratic * z * z


def plane_inlier_mask(points: np.ndarray, plane: np.ndarray, base: float, quadratic: float) -> np.ndarray:
    """Points (n, 3) within the depth-dependent inlier distance of ``plane``."""
    return np.abs(points @ plane[:3] + plane[3]) < _threshold(points[:, 2], base, quadratic)


def _refine(points: np.ndarray, up: np.ndarray, base: float, quadratic: float) -> np.ndarray:
    """Weighted total-least-squares plane through ``points``, normal signed along ``up``; each
    point weighs 1/σ² with σ its inlier distance (the depth noise grows with z²)."""
    w = 1.0 / _threshold(points[:, 2], base, quadratic) ** 2
    c = (points * w[:, None]).sum(axis=0) / w.sum()
    q = points - c
    _, vecs = np.linalg.eigh((q * w[:, None]).T @ q)
    n = vecs[:, 0] if vecs[:, 0] @ up > 0 else -vecs[:, 0]
    return np.array([*n, -n @ c])


def fit_floor(
    points: np.ndarray,
    normals: np.ndarray,
    all_points: np.ndarray,
    up: np.ndarray,
    rng: np.random.Generator,
    carried: np.ndarray | None = None,
    normal_tol_deg: float = 15.0,
    base_m: float = 0.02,
    quadratic: float = 0.004,
    hypotheses: int = 96,
    min_points: int = 60,
    min_support_ratio: float = 0.25,
    score_points: int = 1024,
    min_separation_m: float = 0.10,
) -> FloorFit | None:
    """The floor plane from candidate ``points`` with ``normals`` (m, 3) and the full valid cloud
    ``all_points`` (for the inlier ratio); None when no horizontal plane has support."""
    near = normals @ up > np.cos(np.deg2rad(normal_tol_deg))
    cand = points[near]
    planes: list[tuple[np.ndarray, int]] = []
    remaining = cand
    for _ in range(4):
        if len(remaining) < min_points:
            break
        idx = rng.integers(0, len(remaining), size=(hypotheses, 3))
        p0, p1, p2 = remaining[idx[:, 0]], remaining[idx[:, 1]], remaining[idx[:, 2]]
        n = np.cross(p1 - p0, p2 - p0)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-9
        n, p0 = n[ok] / norm[ok, None], p0[ok]
        n *= np.sign(n @ up)[:, None]
        ok = n @ up > np.cos(np.deg2rad(10.0))
        if not ok.any():
            break
        n, p0 = n[ok], p0[ok]
        d = -np.einsum("ij,ij->i", n, p0)
        # hypotheses are scored on a random subset of at most score_points points
        sub = remaining if len(remaining) <= score_points else remaining[rng.choice(len(remaining), score_points, replace=False)]
        thr = _threshold(sub[:, 2], base_m, quadratic)
        score = (np.abs(sub @ n.T + d) < thr[:, None]).sum(axis=0) * (len(remaining) / len(sub))
        b = int(np.argmax(score))
        if score[b] < min_points:
            break
        plane = np.array([*n[b], d[b]])
        inl = plane_inlier_mask(remaining, plane, base_m, quadratic)
        plane = _refine(remaining[inl], up, base_m, quadratic)
        inl = plane_inlier_mask(remaining, plane, base_m, quadratic)
        planes.append((plane, int(inl.sum())))
        remaining = remaining[~inl]
    if not planes:
        return None
    top = max(s for _, s in planes)
    planes = [(p, s) for p, s in planes if s >= min_support_ratio * top]
    # a weaker plane within min_separation_m of a stronger one is that surface's noise
    planes.sort(key=lambda ps: -ps[1])
    distinct: list[tuple[np.ndarray, int]] = []
    for p, s in planes:
        if all(abs(p[3] - q[3]) >= min_separation_m for q, _ in distinct):
            distinct.append((p, s))
    planes = distinct
    chosen = None
    if carried is not None:
        agree = [
            (p, s) for p, s in planes
            if abs(p[3] - carried[3]) < 0.15 and p[:3] @ carried[:3] > np.cos(np.deg2rad(5.0))
        ]
        if agree:
            chosen = max(agree, key=lambda ps: ps[1])[0]
    if chosen is None:
        chosen = max(planes, key=lambda ps: ps[0][3])[0]
    inl_all = plane_inlier_mask(all_points, chosen, base_m, quadratic)
    chosen = _refine(all_points[inl_all], up, base_m, quadratic)
    inl_all = plane_inlier_mask(all_points, chosen, base_m, quadratic)
    return FloorFit(plane_camera=chosen, inlier_ratio=float(inl_all.mean()))


def find_walls(
    points_abs: np.ndarray,
    normals_abs: np.ndarray,
    axis_tol_deg: float = 10.0,
    gap_m: float = 0.10,
    min_points: int = 40,
) -> list[WallPlane]:
    """Vertical planes along the absolute x or y axis: points (absolute frame) whose normal is
    within ``axis_tol_deg`` of ±x or ±y, split by their coordinate along that axis wherever two
    sorted values are more than ``gap_m`` apart; a group of ≥ ``min_points`` is a wall. The plane's
    normal points to the side its points were seen from; ``extent_m`` is its horizontal length."""
    walls = []
    cos_t = np.cos(np.deg2rad(axis_tol_deg))
    for a in (0, 1):
        for sign in (1.0, -1.0):
            sel = sign * normals_abs[:, a] > cos_t
            if sel.sum() < min_points:
                continue
            coord = points_abs[sel, a]
            along = points_abs[sel, 1 - a]
            order = np.argsort(coord)
            cs = coord[order]
            breaks = np.flatnonzero(np.diff(cs) > gap_m) + 1
            for group in np.split(order, breaks):
                if len(group) < min_points:
                    continue
                c = float(np.median(coord[group]))
                n = np.zeros(3)
                n[a] = sign
                walls.append(WallPlane(plane_abs=np.array([*n, -sign * c]), extent_m=float(np.ptp(along[group]))))
    return walls
