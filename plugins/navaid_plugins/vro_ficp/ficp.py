"""FICP: point-to-plane ICP on the points inside the convex hull of the matched features.

CRC paper §IV.A: "a convex hull is created using the 3D points of the matched SIFT features. The
3D data points within the convex hull are used for ICP calculation." The paper does not say in
which space the hull is taken; here it is the 2D convex hull of the matched features' pixels in
the current image, and the ICP source points are the valid 3D points of the pixels inside it
(equivalently, the 3D points inside the hull's viewing cone). This keeps ICP on the surfaces the
features lie on, where VRO's estimate is already close, and cuts its cost.

Fallback for feature-sparse views (a texture-less floor): when the hull holds less than
``min_hull_fraction`` of the view's surface samples, or when its surfaces leave a motion
unconstrained (the features all lie on one box face: :func:`conditioning` below
``min_conditioning``), or when there is no VRO estimate at all, the source is all of the view's
samples.

The ICP itself is point-to-plane (Chen & Medioni 1991): both views are sampled on a pixel grid
with normals from the organised point image (:func:`surface_samples`, computed once per view); correspondences
are found by projecting the moved source points into the target's organised grid and taking the
nearest target sample closer than ``max_distance_m`` in a small window around that pixel
(:mod:`.projective`: it replaces a k-d tree nearest-neighbour search, which cost most of ICP's
time, and runs compiled without the GIL), residuals are Huber-weighted, and
each Gauss–Newton step is taken only along the directions the surfaces constrain: the Hessian
(rotation scaled by the median range) is eigen-decomposed and directions whose eigenvalue is below
``min_conditioning`` × the largest (``icp_min_conditioning``) are left at the initial (VRO) estimate — the solution
remapping of Zhang, Kaess & Singh (2016, "On degeneracy of optimization-based state estimation
problems"). A corridor (two walls and a floor) leaves the motion along it to the features; a
plane leaves three motions.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from .geometry import adjoint
from .grid_normals import grid_normals
from .projective import gauss_newton, pinhole_fit
from .view import View

__all__ = ["SurfaceSamples", "IcpResult", "surface_samples", "conditioning", "source_points", "point_to_plane_icp"]


@dataclass
class SurfaceSamples:
    """A view's grid-subsampled valid points (M, 3) (m) with unit normals (M, 3) facing the
    camera and their pixels (M, 2) (u, v); the same as an organised grid for projective
    association: ``grid_points``/``grid_normals`` (rows × cols × 3, float64), ``grid_ok`` (rows ×
    cols bool, the M valid ones), grid cell (i, j) at pixel (u, v) = (``first_px`` + ``step_px``·j,
    ``first_px`` + ``step_px``·i), and ``projection`` (fx, fy, cx, cy, e) (px) fitted to the samples
    (:func:`~.projective.pinhole_fit`; None with too few samples). A view's samples are the ICP target
    when it is the reference and the ICP source when it is the current view."""

    points: np.ndarray
    normals: np.ndarray
    pixels: np.ndarray
    grid_points: np.ndarray
    grid_normals: np.ndarray
    grid_ok: np.ndarray
    first_px: int
    step_px: int
    projection: np.ndarray | None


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

    def information_right(self, equivalent_samples: int) -> np.ndarray:
        """6×6 information matrix of T in right-perturbation (body-frame) tangent coordinates,
        (ω, v) order: Ad_Tᵀ (JᵀWJ / σ²) Ad_T, singular along directions the surfaces leave free.

        JᵀWJ/σ² treats every matched point as independent, which neighbouring ToF/depth pixels
        are not; it is therefore scaled by ``equivalent_samples`` / matched: the information of an
        estimate from that many correspondences, the same quantity the bootstrap measures with its
        K = min(0.75 N, 40) draws.
        """
        omega_left = self.hessian / max(self.sigma_m, 1e-6) ** 2 * min(1.0, equivalent_samples / max(1, self.matched))
        A = adjoint(self.T)
        return A.T @ omega_left @ A


def _grid_step(count: int, max_points: int) -> int:
    return max(1, int(np.ceil(np.sqrt(count / max(1, max_points)))))


def surface_samples(view: View, max_points: int = 6000, edge_fraction: float = 0.05) -> SurfaceSamples:
    """The :class:`SurfaceSamples` of ``view`` (cached on it, so a view's normals are computed
    once, whether it is the ICP source now or the target later): valid points on a pixel grid
    (step chosen for about ``max_points`` samples) with normals from the cross product of their
    grid neighbours' differences in the point image (:func:`~.grid_normals.grid_normals`);
    samples across depth edges or on creases are left out, their normals being meaningless."""
    cached = view.cache.get("surface_samples")
    if cached is not None:
        return cached
    s = _grid_step(int(view.valid.sum()), max_points)
    center, unit, ok, points, normals, pixels, projection = _samples(view.rays, view.scale, view.valid, s, edge_fraction)
    samples = SurfaceSamples(points, normals, pixels, center, unit, ok, s, s, None if np.isnan(projection[0]) else projection)
    view.cache["surface_samples"] = samples
    return samples


@numba.njit(cache=True, nogil=True)
def _samples(rays: np.ndarray, scale: np.ndarray, valid: np.ndarray, step: int, edge_fraction: float):
    """Grid normals, the valid cells compacted, and the pinhole fit (NaN when too few), in one
    compiled call (GIL released)."""
    center, unit, ok = grid_normals(rays, scale, valid, step, edge_fraction)
    points, normals, pixels = _compact(center, unit, ok, step)
    return center, unit, ok, points, normals, pixels, pinhole_fit(points, pixels.astype(np.float64))


@numba.njit(cache=True, nogil=True)
def _compact(center: np.ndarray, unit: np.ndarray, ok: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``ok`` cells' points (M, 3), normals (M, 3) and pixels (M, 2) (u, v) = (step + step·j,
    step + step·i), in row-major order (compiled)."""
    m = 0
    for i in range(ok.shape[0]):
        for j in range(ok.shape[1]):
            m += ok[i, j]
    points = np.empty((m, 3))
    normals = np.empty((m, 3))
    pixels = np.empty((m, 2), dtype=np.int64)
    k = 0
    for i in range(ok.shape[0]):
        for j in range(ok.shape[1]):
            if ok[i, j]:
                points[k] = center[i, j]
                normals[k] = unit[i, j]
                pixels[k, 0] = step + step * j
                pixels[k, 1] = step + step * i
                k += 1
    return points, normals, pixels


@numba.njit(cache=True, nogil=True)
def conditioning(points: np.ndarray, normals: np.ndarray) -> float:
    """λ_min / λ_max of the point-to-plane Hessian Σ JᵀJ, J = [(p × n)ᵀ, nᵀ], with the rotation
    part scaled by the median range so that both parts are in metres: near 0 when the surfaces
    leave a motion unconstrained (one plane leaves three). Compiled (GIL released)."""
    n = points.shape[0]
    ranges = np.empty(n)
    for k in range(n):
        ranges[k] = np.sqrt(points[k, 0] ** 2 + points[k, 1] ** 2 + points[k, 2] ** 2)
    inv_d = 1.0 / max(np.median(ranges), 1e-6)
    H = np.zeros((6, 6))
    J = np.empty(6)
    for k in range(n):
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        J[0] = (py * nz - pz * ny) * inv_d
        J[1] = (pz * nx - px * nz) * inv_d
        J[2] = (px * ny - py * nx) * inv_d
        J[3], J[4], J[5] = nx, ny, nz
        for i in range(6):
            for j in range(i, 6):
                H[i, j] += J[i] * J[j]
    for i in range(6):
        for j in range(i):
            H[i, j] = H[j, i]
    ev = np.linalg.eigvalsh(H)
    return ev[0] / ev[-1] if ev[-1] > 0 else 0.0


def source_points(
    samples: SurfaceSamples,
    hull_pixels: np.ndarray | None,
    max_points: int,
    min_hull_fraction: float,
    min_conditioning: float,
) -> tuple[np.ndarray, bool]:
    """ICP source points of the current view (from its ``samples``) and whether they are the
    features' hull's (True) or the whole view's (False, the feature-sparse fallback).

    ``hull_pixels`` (K, 2) (u, v) are the matched features' pixels, or None without VRO. The hull
    is used when it holds at least ``min_hull_fraction`` of the samples and its surfaces constrain
    every motion (:func:`conditioning` ≥ ``min_conditioning``).
    """
    points = samples.points
    if hull_pixels is not None and len(hull_pixels) >= 3:
        hull = cv2.convexHull(np.round(hull_pixels).astype(np.float32)).reshape(-1, 2).astype(np.float64)
        min_count = max(20.0, min_hull_fraction * len(points))
        source = _hull_source(hull, samples.pixels, points, samples.normals, min_count, min_conditioning, max_points)
        if source is not None:
            return source, True
    return points[:: max(1, int(np.ceil(len(points) / max(1, max_points))))], False


@numba.njit(cache=True, nogil=True)
def _hull_source(
    hull: np.ndarray, pixels: np.ndarray, points: np.ndarray, normals: np.ndarray, min_count: float, min_conditioning: float, max_points: int
) -> np.ndarray | None:
    """Every k-th of the ``points`` whose ``pixels`` lie in ``hull`` (k for at most ``max_points``),
    or None when fewer than ``min_count`` do or their :func:`conditioning` is below
    ``min_conditioning`` (compiled, GIL released)."""
    inside = np.flatnonzero(_inside_convex(hull, pixels))
    if inside.size < min_count or conditioning(points[inside], normals[inside]) < min_conditioning:
        return None
    step = max(1, int(np.ceil(inside.size / max(1, max_points))))
    return points[inside[::step]]


@numba.njit(cache=True, nogil=True)
def _inside_convex(hull: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Which ``pixels`` (M, 2) lie inside (or on) the convex polygon ``hull`` (K, 2), whatever
    its orientation (compiled, GIL released)."""
    K = hull.shape[0]
    inside = np.empty(pixels.shape[0], dtype=np.bool_)
    for m in range(pixels.shape[0]):
        u, v = pixels[m, 0], pixels[m, 1]
        pos = True
        neg = True
        for k in range(K):
            a0, a1 = hull[k, 0], hull[k, 1]
            b0, b1 = hull[(k + 1) % K, 0], hull[(k + 1) % K, 1]
            cross = (b0 - a0) * (v - a1) - (b1 - a1) * (u - a0)
            pos = pos and cross >= 0
            neg = neg and cross <= 0
        inside[m] = pos or neg
    return inside


def point_to_plane_icp(
    source: np.ndarray,
    target: SurfaceSamples,
    T_init: np.ndarray,
    max_distance_m: float = 0.05,
    huber_m: float = 0.01,
    iterations: int = 15,
    min_conditioning: float = 3e-3,
    tolerance: float = 1e-5,
    max_window: int = 8,
) -> IcpResult | None:
    """Refine T_ref_cur from ``T_init`` by aligning ``source`` (current-view points) to ``target``.

    Compiled iterations (:func:`~.projective.gauss_newton`); correspondences by projective association: the
    nearest target sample within ``max_distance_m`` among the grid cells around each moved
    source point's projection (at most ``max_window`` cells each side). Returns None when fewer
    than 20 points find a correspondence.
    """
    if target.projection is None:
        return None
    source = np.ascontiguousarray(source, dtype=np.float64)
    scale = float(np.median(np.linalg.norm(source, axis=1)))
    T, H, matched, swr2, sr2, it = gauss_newton(
        source, np.array(T_init, dtype=np.float64), target.grid_points, target.grid_normals, target.grid_ok,
        target.projection, float(target.first_px), float(target.step_px), max_window, max_distance_m, huber_m,
        iterations, scale, min_conditioning, tolerance,
    )
    if matched < 20:
        return None
    dof = max(1, matched - 6)
    sigma = float(np.sqrt(swr2 / dof))
    return IcpResult(
        T=T,
        rmse_m=float(np.sqrt(sr2 / matched)),
        overlap=matched / max(1, len(source)),
        hessian=H,
        sigma_m=sigma,
        matched=matched,
        iterations=it,
    )
