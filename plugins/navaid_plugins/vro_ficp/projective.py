"""Projective data association and the point-to-plane normal equations of one ICP step (numba).

FICP's target is an organised point image (the grid samples of :func:`.ficp.surface_samples`,
rows × cols × 3, with normals), so a source point's correspondence is found by projection
instead of a nearest-neighbour search (the standard association for range images, e.g. Blais &
Levine 1995, Newcombe et al. 2011): the source point, moved by the current estimate T_ref_cur,
is projected with the target's pinhole model into the target grid, and its correspondence is
the nearest valid target sample (Euclidean 3D distance, within ``max_distance_m``) among the
grid cells around that pixel. The window is sized per point so that it holds every sample that
can lie within ``max_distance_m`` of it: a sample at that distance projects at most
f·d/(z − d) pixels away (z the point's depth, f the focal length, a bound exact up to the lens
distortion the fitted pinhole leaves out), so the correspondences are those of an exhaustive
nearest-neighbour search gated at ``max_distance_m`` (what a k-d tree gave before) while the
search stays bounded (at most ``max_window`` cells each side). Within the window the cells are
visited ring by ring outwards from the projection, and the search stops once no farther ring can
hold a nearer sample (the bound, widened by the fitted pinhole's largest residual e, is derived
in the kernel): the correspondences are those of examining the whole window, found ~3× faster on
the sim's pinhole points (usually within two rings); on SR4000 XYZ (e ≈ 12 px) most of the
window is still examined. This replaces the k-d tree: no tree to build per view, and the whole
step (association, Huber weights, JᵀWJ and JᵀWr) runs in one compiled pass that releases the GIL.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["pinhole_fit", "point_to_plane_system", "gauss_newton"]


@numba.njit(cache=True, nogil=True)
def pinhole_fit(points: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """(fx, fy, cx, cy, e) of the pinhole projection u = fx·X/Z + cx, v = fy·Y/Z + cy (px) that best
    fits (least squares: a line per axis) a view's camera-frame ``points`` (N, 3) float64 (m) and
    their ``pixels`` (N, 2) float64 (u, v), and e (px) the largest pixel residual of that fit over
    the points (along either axis); all NaN with fewer than 10 points in front of the camera.

    Fitted on the view's own samples rather than read from the frame's intrinsics, so that it
    matches the points exactly as the sensor delivered them (an SR4000's XYZ need not follow its
    nominal intrinsics); the lens distortion it leaves out is e, which widens the search.
    Compiled (GIL released).
    """
    front = np.flatnonzero(points[:, 2] > 1e-6)
    out = np.full(5, np.nan)
    if front.size < 10:
        return out
    out[4] = 0.0
    for axis in range(2):
        x = points[front, axis] / points[front, 2]
        y = pixels[front, axis]
        xm, ym = x.mean(), y.mean()
        dx = x - xm
        a = np.sum(dx * (y - ym)) / max(np.sum(dx * dx), 1e-300)
        out[axis] = a
        out[2 + axis] = ym - a * xm
        out[4] = max(out[4], np.max(np.abs(a * x + out[2 + axis] - y)))
    return out


@numba.njit(cache=True, nogil=True)
def point_to_plane_system(
    source: np.ndarray,
    T: np.ndarray,
    grid_points: np.ndarray,
    grid_normals: np.ndarray,
    grid_ok: np.ndarray,
    projection: np.ndarray,
    first_px: float,
    step_px: float,
    max_window: int,
    max_distance_m: float,
    huber_m: float,
) -> tuple[np.ndarray, np.ndarray, int, float, float]:
    """One point-to-plane Gauss–Newton system of ``source`` (N, 3) moved by ``T`` (4×4) against
    the target grid (rows × cols samples at pixel ``first_px + step_px·index``, ``grid_ok`` the
    valid ones), projected with ``projection`` = (fx, fy, cx, cy, e) (:func:`pinhole_fit`); the search window is
    ⌈f·d/(z − d)/step⌉ cells each side (d = ``max_distance_m``), at most ``max_window``.

    Returns (H = JᵀWJ (6×6), g = JᵀWr (6,), matched count, Σ w·r², Σ r²), with the left
    perturbation in (ω, v) order: J = [(q × n)ᵀ, nᵀ] for the moved point q and the target normal
    n, r = (q − p)·n, Huber weight w = min(1, huber_m / |r|).
    """
    H = np.zeros((6, 6))
    g = np.zeros(6)
    rows, cols = grid_ok.shape
    fx, fy, cx, cy, fit_error = projection[0], projection[1], projection[2], projection[3], projection[4]
    max_d2 = max_distance_m * max_distance_m
    matched = 0
    swr2 = 0.0
    sr2 = 0.0
    J = np.empty(6)
    for k in range(source.shape[0]):
        sx, sy, sz = source[k, 0], source[k, 1], source[k, 2]
        qx = T[0, 0] * sx + T[0, 1] * sy + T[0, 2] * sz + T[0, 3]
        qy = T[1, 0] * sx + T[1, 1] * sy + T[1, 2] * sz + T[1, 3]
        qz = T[2, 0] * sx + T[2, 1] * sy + T[2, 2] * sz + T[2, 3]
        if qz <= 1e-6:
            continue
        ci = int(np.floor((fx * qx / qz + cx - first_px) / step_px + 0.5))
        ri = int(np.floor((fy * qy / qz + cy - first_px) / step_px + 0.5))
        near = qz - max_distance_m
        window = max_window if near <= 1e-6 else min(max_window, int(np.ceil(max(fx, fy) * max_distance_m / near / step_px)))
        if ri < -window or ri >= rows + window or ci < -window or ci >= cols + window:
            continue
        # rings of cells at Chebyshev distance k around (ri, ci), nearest first; a sample in ring
        # k + 1 sits at least (k + ½)·step px from the projection along one axis, so its own
        # projection is at least p = (k + ½)·step − e px away (e: the fit's largest residual), and
        # the sample at least p·z/(F + p) m from the point (F: the focal length times the ray's
        # obliquity, |Δu| ≤ fx·δ·√(1 + (x/z)²)/(z − δ)): once that exceeds the best distance,
        # no farther ring can hold a nearer sample
        f_oblique = max(fx * np.sqrt(1.0 + (qx / qz) ** 2), fy * np.sqrt(1.0 + (qy / qz) ** 2))
        best = max_d2
        br = -1
        bc = -1
        for k in range(window + 1):
            for r in range(max(0, ri - k), min(rows, ri + k + 1)):
                # the ring's first and last rows whole; in between only its two end columns
                whole_row = r == ri - k or r == ri + k
                for c in range(ci - k, ci + k + 1, 1 if whole_row else 2 * k):
                    if c < 0 or c >= cols or not grid_ok[r, c]:
                        continue
                    dx = qx - grid_points[r, c, 0]
                    dy = qy - grid_points[r, c, 1]
                    dz = qz - grid_points[r, c, 2]
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 < best:
                        best = d2
                        br = r
                        bc = c
            p = (k + 0.5) * step_px - fit_error
            if br >= 0 and p > 0:
                gap = p * qz / (f_oblique + p)
                if gap * gap >= best:
                    break
        if br < 0:
            continue
        nx, ny, nz = grid_normals[br, bc, 0], grid_normals[br, bc, 1], grid_normals[br, bc, 2]
        res = (qx - grid_points[br, bc, 0]) * nx + (qy - grid_points[br, bc, 1]) * ny + (qz - grid_points[br, bc, 2]) * nz
        a = abs(res)
        w = 1.0 if a <= huber_m else huber_m / a
        J[0] = qy * nz - qz * ny
        J[1] = qz * nx - qx * nz
        J[2] = qx * ny - qy * nx
        J[3] = nx
        J[4] = ny
        J[5] = nz
        for i in range(6):
            wi = w * J[i]
            g[i] += wi * res
            for j in range(i, 6):
                H[i, j] += wi * J[j]
        matched += 1
        swr2 += w * res * res
        sr2 += res * res
    for i in range(6):
        for j in range(i):
            H[i, j] = H[j, i]
    return H, g, matched, swr2, sr2


@numba.njit(cache=True, nogil=True)
def _constrained_step(H: np.ndarray, g: np.ndarray, depth: float, min_conditioning: float) -> np.ndarray:
    """Gauss–Newton step −H⁻¹g restricted to the well-constrained eigen-directions of H (rotation
    scaled by ``depth`` so that eigenvalues compare in metres)."""
    S = np.ones(6)
    S[:3] = 1.0 / max(depth, 1e-6)
    Hs = H * np.outer(S, S)
    lam, V = np.linalg.eigh(Hs)
    gs = S * g
    step_s = np.zeros(6)
    for k in range(6):
        if lam[k] >= min_conditioning * lam[5]:
            step_s -= V[:, k] * ((V[:, k] @ gs) / lam[k])
    return S * step_s


@numba.njit(cache=True, nogil=True)
def _apply_left(xi: np.ndarray, T: np.ndarray) -> np.ndarray:
    """[exp(ω) | v] · T for the tangent ``xi`` = (ω, v): rotation by Rodrigues' formula,
    translation not coupled to rotation (a first-order retraction: for the small steps ICP takes
    it equals the true exponential to first order)."""
    theta = np.sqrt(xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2)
    K = np.array([[0.0, -xi[2], xi[1]], [xi[2], 0.0, -xi[0]], [-xi[1], xi[0], 0.0]])
    if theta < 1e-9:
        R = np.eye(3) + K
    else:
        R = np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * (K @ K)
    D = np.eye(4)
    D[:3, :3] = R
    D[:3, 3] = xi[3:]
    return D @ T


@numba.njit(cache=True, nogil=True)
def gauss_newton(
    source: np.ndarray,
    T_init: np.ndarray,
    grid_points: np.ndarray,
    grid_normals: np.ndarray,
    grid_ok: np.ndarray,
    projection: np.ndarray,
    first_px: float,
    step_px: float,
    max_window: int,
    max_distance_m: float,
    huber_m: float,
    iterations: int,
    depth: float,
    min_conditioning: float,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, int, float, float, int]:
    """Point-to-plane ICP iterations (:func:`point_to_plane_system` then a step along the
    directions whose eigenvalue, rotation scaled by ``depth``, is at least ``min_conditioning``
    × the largest) until both step parts are below ``tolerance`` or after ``iterations``.

    Returns (T, H, matched, Σ w·r², Σ r², iterations taken) of the last system; matched < 20
    means too few correspondences (the iterations stopped there).
    """
    T = T_init.copy()
    H = np.zeros((6, 6))
    matched, swr2, sr2 = 0, 0.0, 0.0
    it = 0
    for it in range(1, iterations + 1):
        H, g, matched, swr2, sr2 = point_to_plane_system(
            source, T, grid_points, grid_normals, grid_ok, projection, first_px, step_px, max_window, max_distance_m, huber_m
        )
        if matched < 20:
            break
        xi = _constrained_step(H, g, depth, min_conditioning)
        T = _apply_left(xi, T)
        if np.sqrt(xi[0] ** 2 + xi[1] ** 2 + xi[2] ** 2) < tolerance and np.sqrt(xi[3] ** 2 + xi[4] ** 2 + xi[5] ** 2) < tolerance:
            break
    return T, H, matched, swr2, sr2, it
