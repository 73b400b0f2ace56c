"""FICP: point-to-plane ICP on the points inside the convex hull of the matched features.

CRC paper §IV.A: "a convex hull is created using the 3D points of the matched SIFT features. The
3D data points within the convex hull are used for ICP calculation." The paper does not say in
which space the hull is taken; here it is the 2D convex hull of the matched features' pixels in
the current image, and the ICP source points are the valid 3D points of the pixels inside it
(equivalently, the 3D points inside the hull's viewing cone). This keeps ICP on the surfaces the
features lie on, where VRO's estimate is already close, and cuts its cost.

Fallback for feature-sparse views (a texture-less floor): when the hull covers less than
``min_hull_fraction`` of the valid pixels (or there is no VRO estimate at all), the source is all
valid points, subsampled on a regular pixel grid.

The ICP itself is point-to-plane (Chen & Medioni 1991): target points come from a pixel-grid
subsampling of the reference view with normals from the organised point image, correspondences
are nearest neighbours (k-d tree) closer than ``max_distance_m``, residuals are Huber-weighted, and
each Gauss–Newton step is damped by ``damping`` (Levenberg) so that directions the geometry does
not constrain (a single plane leaves three of the six unconstrained) stay at the initial estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .geometry import adjoint, se3_exp_left, transform_points
from .view import View

__all__ = ["IcpTarget", "IcpResult", "icp_target", "source_points", "point_to_plane_icp"]


@dataclass
class IcpTarget:
    """Reference-view points (M, 3) (m), unit normals (M, 3) facing the camera, and their k-d tree."""

    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree


@dataclass
class IcpResult:
    """``T`` = T_ref_cur (4×4); ``rmse_m`` RMS point-to-plane residual of the matched points;
    ``overlap`` fraction of source points that found a correspondence; ``hessian`` 6×6 JᵀWJ
    at the solution (left perturbation, (ω, v) order); ``sigma_m`` residual standard deviation;
    ``matched`` number of correspondences; ``iterations`` Gauss–Newton steps taken."""

    T: np.ndarray
    rmse_m: float
    overlap: float
    hessian: np.ndarray
    sigma_m: float
    matched: int
    iterations: int

    def covariance_right(self, equivalent_samples: int) -> np.ndarray:
        """6×6 covariance of T in right-perturbation (body-frame) tangent coordinates.

        σ²(JᵀWJ)⁻¹ treats every matched point as independent, which neighbouring ToF/depth
        pixels are not; it is therefore scaled by matched / ``equivalent_samples``: the spread of
        an estimate from that many correspondences, the same quantity the bootstrap measures
        with its K = min(0.75 N, 40) draws.
        """
        H = self.hessian + 1e-9 * np.eye(6)
        cov_left = self.sigma_m**2 * np.linalg.inv(H) * max(1.0, self.matched / equivalent_samples)
        A = adjoint(np.linalg.inv(self.T))
        return A @ cov_left @ A.T


def _grid_step(count: int, max_points: int) -> int:
    return max(1, int(np.ceil(np.sqrt(count / max(1, max_points)))))


def icp_target(view: View, max_points: int = 6000, edge_fraction: float = 0.05) -> IcpTarget:
    """The ICP target of ``view`` (cached on it): grid-subsampled valid points with normals from
    the cross product of their neighbours' differences in the point image."""
    cached = view.cache.get("icp_target")
    if cached is not None:
        return cached
    s = _grid_step(int(view.valid.sum()), max_points)
    P = view.points
    V = view.valid
    h, w = view.shape
    rows = np.arange(s, h - s, s)
    cols = np.arange(s, w - s, s)
    r, c = np.meshgrid(rows, cols, indexing="ij")
    center = P[r, c]
    du = P[r, c + s] - P[r, c - s]
    dv = P[r + s, c] - P[r - s, c]
    ok = V[r, c] & V[r, c + s] & V[r, c - s] & V[r + s, c] & V[r - s, c]
    # a neighbour whose range jumps by more than edge_fraction·s of the centre's is across a
    # depth edge: the normal there would be meaningless
    R = np.linalg.norm(P, axis=2)
    rc = R[r, c]
    for rn in (R[r, c + s], R[r, c - s], R[r + s, c], R[r - s, c]):
        ok &= np.abs(rn - rc) <= edge_fraction * s * rc
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=2)
    ok &= norm > 1e-9
    points = center[ok].astype(np.float64)
    normals = (n[ok] / norm[ok][:, None]).astype(np.float64)
    flip = np.einsum("ij,ij->i", normals, points) > 0
    normals[flip] *= -1.0
    target = IcpTarget(points, normals, cKDTree(points))
    view.cache["icp_target"] = target
    return target


def source_points(view: View, hull_pixels: np.ndarray | None, max_points: int, min_hull_fraction: float) -> tuple[np.ndarray, bool]:
    """ICP source points of the current ``view`` and whether they are the hull's (True) or the
    whole view's fallback (False).

    ``hull_pixels`` (K, 2) (u, v) are the matched features' pixels, or None without VRO.
    """
    valid = view.valid
    in_hull = None
    if hull_pixels is not None and len(hull_pixels) >= 3:
        hull = cv2.convexHull(np.round(hull_pixels).astype(np.int32))
        mask = np.zeros(valid.shape, np.uint8)
        cv2.fillConvexPoly(mask, hull, 1)
        in_hull = valid & (mask > 0)
    total = int(valid.sum())
    use_hull = in_hull is not None and total > 0 and in_hull.sum() >= min_hull_fraction * total
    region = in_hull if use_hull else valid
    count = int(region.sum())
    s = _grid_step(count, max_points)
    sub = np.zeros_like(region)
    sub[s // 2 :: s, s // 2 :: s] = True
    return view.points[region & sub].astype(np.float64), use_hull


def point_to_plane_icp(
    source: np.ndarray,
    target: IcpTarget,
    T_init: np.ndarray,
    max_distance_m: float = 0.05,
    huber_m: float = 0.01,
    iterations: int = 15,
    damping: float = 1e-3,
    tolerance: float = 1e-5,
) -> IcpResult | None:
    """Refine T_ref_cur from ``T_init`` by aligning ``source`` (current-view points) to ``target``.

    Returns None when fewer than 20 points find a correspondence. ``damping`` is relative to the
    mean diagonal of JᵀWJ.
    """
    T = np.array(T_init, dtype=np.float64)
    H = np.zeros((6, 6))
    r = np.zeros(0)
    w = np.zeros(0)
    matched = 0
    it = 0
    for it in range(1, iterations + 1):
        moved = transform_points(T, source)
        dist, idx = target.tree.query(moved, distance_upper_bound=max_distance_m)
        ok = np.isfinite(dist)
        matched = int(ok.sum())
        if matched < 20:
            return None
        q = moved[ok]
        n = target.normals[idx[ok]]
        r = np.einsum("ij,ij->i", q - target.points[idx[ok]], n)
        w = np.where(np.abs(r) <= huber_m, 1.0, huber_m / np.maximum(np.abs(r), 1e-12))
        J = np.concatenate([np.cross(q, n), n], axis=1)
        Jw = J * w[:, None]
        H = Jw.T @ J
        g = Jw.T @ r
        lam = damping * float(np.trace(H)) / 6.0
        xi = -np.linalg.solve(H + lam * np.eye(6), g)
        T = se3_exp_left(xi) @ T
        if np.linalg.norm(xi[:3]) < tolerance and np.linalg.norm(xi[3:]) < tolerance:
            break
    dof = max(1, matched - 6)
    sigma = float(np.sqrt(np.sum(w * r**2) / dof))
    return IcpResult(
        T=T,
        rmse_m=float(np.sqrt(np.mean(r**2))),
        overlap=matched / max(1, len(source)),
        hessian=H,
        sigma_m=sigma,
        matched=matched,
        iterations=it,
    )
