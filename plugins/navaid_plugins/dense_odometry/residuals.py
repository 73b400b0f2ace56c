"""Photometric and inverse-depth residuals, their Jacobians, robust Student-t weights (numba).

For a keyframe point p (keyframe camera frame, m) with keyframe intensity I_k(p) and the current
estimate T = T_cur_key, p' = R p + t, and u' = π(p') its pixel in the current image:

* photometric residual  r_I = I_c(u') − I_k(p)            (intensity in [0, 1]);
* geometric residual    r_ρ = ρ_c(u') − 1 / p'_z           (inverse depth, 1/m),

as in Gutiérrez-Gómez, Mayol-Cuevas, Guerrero, ICRA 2015. Both are differentiated with respect to a
left perturbation δ = (υ, ω) of T (translation first; T ← exp(δ)·T): ∂p'/∂δ = [I | −[p']×], so for
a row a = ∂r/∂p' the Jacobian row is (a, p' × a). Image values and gradients at u' come from
bilinear interpolation of the current frame; the gradients are central differences of bilinear
samples one pixel apart. An inverse-depth sample needs its four neighbours valid and within
``edge_ratio`` of one another (no interpolation across depth discontinuities).

Weights follow the Student-t model (ν degrees of freedom, Kerl et al. 2013): w = (ν + 1)/(ν + r²/σ²)
with the scale σ re-estimated by the fixed point σ² = mean(w r²). Each residual type has its own σ,
so the joint cost Σ ρ_t(r_I/σ_I) + Σ ρ_t(r_ρ/σ_ρ) weighs the two kinds of error by their measured
noise: the principled relative weighting (the inverse-depth noise being nearly homoscedastic).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["linearise", "student_t_scale", "normal_equations"]

#: fast-math flags without ``nnan``/``ninf``: the samplers signal "no value" with NaN.
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@numba.njit(cache=True, nogil=True, inline="always")
def _sample(image, u, v):
    """Bilinear value at (u, v) (px); NaN when the 2×2 support leaves the image."""
    h, w = image.shape
    x0 = int(math.floor(u))
    y0 = int(math.floor(v))
    if x0 < 0 or y0 < 0 or x0 + 1 >= w or y0 + 1 >= h:
        return np.nan
    ax = u - x0
    ay = v - y0
    top = (1.0 - ax) * image[y0, x0] + ax * image[y0, x0 + 1]
    bottom = (1.0 - ax) * image[y0 + 1, x0] + ax * image[y0 + 1, x0 + 1]
    return (1.0 - ay) * top + ay * bottom


@numba.njit(cache=True, nogil=True, inline="always")
def _sample_inverse_depth(rho, u, v, edge_ratio):
    """Bilinear inverse depth at (u, v); NaN when a neighbour is invalid or they straddle an edge."""
    h, w = rho.shape
    x0 = int(math.floor(u))
    y0 = int(math.floor(v))
    if x0 < 0 or y0 < 0 or x0 + 1 >= w or y0 + 1 >= h:
        return np.nan
    a = rho[y0, x0]
    b = rho[y0, x0 + 1]
    c = rho[y0 + 1, x0]
    d = rho[y0 + 1, x0 + 1]
    lo = min(min(a, b), min(c, d))
    if lo <= 0.0:
        return np.nan
    hi = max(max(a, b), max(c, d))
    if hi - lo > edge_ratio * lo:
        return np.nan
    ax = u - x0
    ay = v - y0
    return (1.0 - ay) * ((1.0 - ax) * a + ax * b) + ay * ((1.0 - ax) * c + ax * d)


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def linearise(points, ref_gray, T, fx, fy, cx, cy, gray, rho, edge_ratio, sigma_i, sigma_d, nu, r_i, j_i, ok_i, r_d, j_d, ok_d):
    """Residuals and Jacobian rows of every keyframe point under T = T_cur_key (see module doc).

    ``points`` N×3 keyframe-frame points (m), ``ref_gray`` their N keyframe intensities; ``gray``,
    ``rho`` the current level's intensity and inverse depth; fills the N-vectors ``r_i``/``r_d``,
    the N×6 ``j_i``/``j_d`` and the boolean masks ``ok_i``/``ok_d``. Returns (the number of points
    that project inside the current image (the overlap), the robust cost
    Σ (ν + 1)/2 · log(1 + r²/(ν σ²)) of the residuals of each kind whose scale ``sigma_i`` /
    ``sigma_d`` is > 0, the cost :func:`normal_equations` reports; 0 for a kind of scale 0).
    """
    h, w = gray.shape
    visible = 0
    cost = 0.0
    half_nu1 = 0.5 * (nu + 1.0)
    inv_nu_si2 = 1.0 / (nu * sigma_i * sigma_i) if sigma_i > 0.0 else 0.0
    inv_nu_sd2 = 1.0 / (nu * sigma_d * sigma_d) if sigma_d > 0.0 else 0.0
    for k in range(points.shape[0]):
        ok_i[k] = False
        ok_d[k] = False
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        x = T[0, 0] * px + T[0, 1] * py + T[0, 2] * pz + T[0, 3]
        y = T[1, 0] * px + T[1, 1] * py + T[1, 2] * pz + T[1, 3]
        z = T[2, 0] * px + T[2, 1] * py + T[2, 2] * pz + T[2, 3]
        if z <= 1e-6:
            continue
        iz = 1.0 / z
        u = fx * x * iz + cx
        v = fy * y * iz + cy
        if not (1.0 <= u < w - 2.0 and 1.0 <= v < h - 2.0):
            continue
        visible += 1
        # photometric
        value = _sample(gray, u, v)
        gx = 0.5 * (_sample(gray, u + 1.0, v) - _sample(gray, u - 1.0, v))
        gy = 0.5 * (_sample(gray, u, v + 1.0) - _sample(gray, u, v - 1.0))
        if not (math.isnan(value) or math.isnan(gx) or math.isnan(gy)):
            ax = gx * fx * iz
            ay = gy * fy * iz
            az = -(ax * x + ay * y) * iz
            r = value - ref_gray[k]
            r_i[k] = r
            cost += half_nu1 * math.log1p(r * r * inv_nu_si2)
            j_i[k, 0] = ax
            j_i[k, 1] = ay
            j_i[k, 2] = az
            j_i[k, 3] = y * az - z * ay
            j_i[k, 4] = z * ax - x * az
            j_i[k, 5] = x * ay - y * ax
            ok_i[k] = True
        # geometric (inverse depth)
        value = _sample_inverse_depth(rho, u, v, edge_ratio)
        if math.isnan(value):
            continue
        dx = 0.5 * (_sample_inverse_depth(rho, u + 1.0, v, edge_ratio) - _sample_inverse_depth(rho, u - 1.0, v, edge_ratio))
        dy = 0.5 * (_sample_inverse_depth(rho, u, v + 1.0, edge_ratio) - _sample_inverse_depth(rho, u, v - 1.0, edge_ratio))
        if math.isnan(dx) or math.isnan(dy):
            continue
        ax = dx * fx * iz
        ay = dy * fy * iz
        az = -(ax * x + ay * y) * iz + iz * iz
        r = value - iz
        r_d[k] = r
        cost += half_nu1 * math.log1p(r * r * inv_nu_sd2)
        j_d[k, 0] = ax
        j_d[k, 1] = ay
        j_d[k, 2] = az
        j_d[k, 3] = y * az - z * ay
        j_d[k, 4] = z * ax - x * az
        j_d[k, 5] = x * ay - y * ax
        ok_d[k] = True
    return visible, cost


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def student_t_scale(r, ok, nu, sigma0, iterations):
    """Scale σ of the Student-t distribution (ν dof) fitted to the residuals r[ok]: at most
    ``iterations`` steps of the fixed point σ² = mean((ν + 1)/(ν + r²/σ²) · r²), started from
    ``sigma0`` (a previous estimate) or, when it is 0, from the RMS. 0 when there are no residuals."""
    n = 0
    s2 = 0.0
    for k in range(r.shape[0]):
        if ok[k]:
            s2 += r[k] * r[k]
            n += 1
    if n == 0 or s2 <= 0.0:
        return 0.0
    s2 = sigma0 * sigma0 if sigma0 > 0.0 else s2 / n
    for _ in range(iterations):
        acc = 0.0
        for k in range(r.shape[0]):
            if ok[k]:
                e = r[k] * r[k]
                acc += e * (nu + 1.0) / (nu + e / s2)
        new = acc / n
        if new <= 0.0:
            return 0.0
        done = abs(new - s2) < 1e-4 * s2
        s2 = new
        if done:
            break
    return math.sqrt(s2)


@numba.njit(cache=True, nogil=True, fastmath=_FAST)
def normal_equations(r, J, ok, sigma, nu, H, g):
    """Add the Student-t-weighted Gauss-Newton terms Σ w/σ² JᵀJ to H (6×6) and Σ w/σ² Jᵀr to g (6)
    for the residuals r[ok] of scale σ. Returns (robust cost, count, inliers): the cost is
    Σ (ν + 1)/2 · log(1 + r²/(ν σ²)); an inlier has |r| < 3σ."""
    inv_s2 = 1.0 / (sigma * sigma)
    cost = 0.0
    count = 0
    inliers = 0
    for k in range(r.shape[0]):
        if not ok[k]:
            continue
        e = r[k] * r[k] * inv_s2
        wk = (nu + 1.0) / (nu + e) * inv_s2
        cost += 0.5 * (nu + 1.0) * math.log1p(e / nu)
        count += 1
        if e < 9.0:
            inliers += 1
        for a in range(6):
            ja = J[k, a] * wk
            g[a] += ja * r[k]
            for b in range(a, 6):
                H[a, b] += ja * J[k, b]
    for a in range(6):
        for b in range(a):
            H[a, b] = H[b, a]
    return cost, count, inliers
