"""Coarse-to-fine Levenberg–Marquardt on SE(3) of the joint photometric + inverse-depth cost.

At each pyramid level, coarsest first, the solver linearises every keyframe point of that level at
the current T = T_cur_key (:func:`residuals.linearise`), re-estimates the Student-t scales σ_I and
σ_ρ, builds the normal equations of both residual kinds and solves (H + λ·diag(H)) δ = −g. The step
T ← exp(δ)·T is kept when the robust cost (at the scales of the linearisation point) went down and λ
is halved; otherwise it is undone and λ quadrupled (Levenberg–Marquardt). A level ends when the step
is below ``min_step`` (rad and m) or after its iteration budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .residuals import linearise, normal_equations, student_t_scale

__all__ = ["se3_exp", "se3_log", "KeyLevel", "Alignment", "SolverSettings", "align"]


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


@numba.njit(cache=True, nogil=True)
def se3_exp(xi: np.ndarray) -> np.ndarray:
    """4×4 transform exp(ξ^) of a twist ξ = (υ, ω) (float64 6-vector): translation part υ (m)
    first, rotation ω (rad). R = I + a W + b W², t = (I + b W + c W²) υ with W = [ω]×, θ = |ω|,
    a = sin θ/θ, b = (1 − cos θ)/θ², c = (θ − sin θ)/θ³ (first-order terms below θ = 1e-8)."""
    w0, w1, w2 = xi[3], xi[4], xi[5]
    theta = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    W = np.array([[0.0, -w2, w1], [w2, 0.0, -w0], [-w1, w0, 0.0]])
    W2 = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                W2[i, j] += W[i, k] * W[k, j]
    if theta < 1e-8:
        a, b, vb, vc = 1.0, 0.0, 0.5, 0.0
    else:
        a = math.sin(theta) / theta
        b = (1.0 - math.cos(theta)) / (theta * theta)
        vc = (theta - math.sin(theta)) / (theta * theta * theta)
        vb = b
    T = np.eye(4)
    for i in range(3):
        for j in range(3):
            T[i, j] += a * W[i, j] + b * W2[i, j]
    for i in range(3):
        acc = 0.0
        for j in range(3):
            V = (1.0 if i == j else 0.0) + vb * W[i, j] + vc * W2[i, j]
            acc += V * xi[j]
        T[i, 3] = acc
    return T


def se3_log(T: np.ndarray) -> np.ndarray:
    """Twist ξ = (υ, ω) with exp(ξ^) = T (inverse of :func:`se3_exp`, |ω| < π)."""
    R, t = T[:3, :3], T[:3, 3]
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(cos))
    if theta < 1e-8:
        w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        W = _skew(w)
        V_inv = np.eye(3) - 0.5 * W
    else:
        w = theta / (2.0 * np.sin(theta)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        W = _skew(w)
        half = 0.5 * theta
        V_inv = np.eye(3) - 0.5 * W + (1.0 - half / np.tan(half)) / theta**2 * W @ W
    return np.concatenate([V_inv @ t, w])


@dataclass(frozen=True)
class KeyLevel:
    """The keyframe's selected pixels at one pyramid level: ``points`` N×3 (m, keyframe camera
    frame, float64) and their intensities ``gray`` (N, float64)."""

    points: np.ndarray
    gray: np.ndarray


@dataclass
class Alignment:
    """Result of :func:`align` at the finest level used.

    ``T_cur_key`` 4×4; ``hessian`` the 6×6 Gauss-Newton information of δ = (υ, ω) (residuals
    normalised by their σ); ``cost`` the robust cost per residual; ``overlap`` the fraction of the
    keyframe's points that project into the current image; ``inlier_ratio`` the fraction of valid
    residuals within 3σ among the keyframe's points; ``valid`` the number of residuals used;
    ``sigma_intensity`` / ``sigma_inverse_depth`` the final Student-t scales; ``iterations`` all levels'.
    """

    T_cur_key: np.ndarray
    hessian: np.ndarray
    cost: float
    overlap: float
    inlier_ratio: float
    valid: int
    sigma_intensity: float
    sigma_inverse_depth: float
    iterations: int


@dataclass(frozen=True)
class SolverSettings:
    """``iterations`` per level, coarsest first (the last repeats for the finer levels: the
    coarsest level starts from the prediction, the finer ones from an estimate within a pixel of
    theirs); ``nu`` Student-t degrees of freedom; ``min_step``
    convergence threshold on |δ| (m and rad); ``edge_ratio`` of the inverse-depth sampler;
    ``finest_level`` the finest level optimised (0 = full resolution); ``photometric`` /
    ``geometric`` switch either residual kind off (for ablations); ``min_sigma_intensity`` and
    ``min_sigma_inverse_depth`` (1/m) floor the Student-t scales at the sensor's noise floor (the
    8-bit quantisation of intensity, 1/(255·√12); a fraction of the Kinect's inverse-depth step
    1/(8·f·b) ≈ 0.003 m⁻¹), so that on near-perfect data the scale does not collapse to 0 and make
    the weights, and the relative weighting of the two residual kinds, degenerate."""

    iterations: tuple[int, ...] = (8, 6, 4)
    nu: float = 2.0
    min_step: float = 1e-5
    edge_ratio: float = 0.1
    finest_level: int = 0
    photometric: bool = True
    geometric: bool = True
    min_sigma_intensity: float = 1.0 / (255.0 * np.sqrt(12.0))
    min_sigma_inverse_depth: float = 1e-3


@numba.njit(cache=True, nogil=True)
def _solve_spd(A: np.ndarray, b: np.ndarray):
    """(x, True) with A x = b by Cholesky for a 6×6 symmetric positive-definite A; (0, False) when
    A is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:
                    return np.zeros(n), False
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    y = np.zeros(n)
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]
    return x, True


@numba.njit(cache=True, nogil=True)
def _scale(r, ok, enabled, nu, sigma0, iterations, floor):
    """Re-estimated Student-t scale of one residual kind, floored at the sensor's noise floor;
    0 when the kind is switched off or has no residuals."""
    if not enabled:
        return 0.0
    s = student_t_scale(r, ok, nu, sigma0, iterations)
    return max(s, floor) if s > 0.0 else 0.0


@numba.njit(cache=True, nogil=True)
def _system(r_i, j_i, ok_i, s_i, r_d, j_d, ok_d, s_d, nu):
    """Normal equations (H, g) and (robust cost, count, inliers) of both kinds at their scales."""
    H = np.zeros((6, 6))
    g = np.zeros(6)
    cost = 0.0
    count = 0
    inliers = 0
    if s_i > 0.0:
        c, n, k = normal_equations(r_i, j_i, ok_i, s_i, nu, H, g)
        cost, count, inliers = cost + c, count + n, inliers + k
    if s_d > 0.0:
        c, n, k = normal_equations(r_d, j_d, ok_d, s_d, nu, H, g)
        cost, count, inliers = cost + c, count + n, inliers + k
    return H, g, cost, count, inliers


@numba.njit(cache=True, nogil=True)
def _align_level(points, ref_gray, T, fx, fy, cx, cy, gray, rho, edge_ratio, nu, budget, min_step, photometric, geometric, min_s_i, min_s_d):
    """Levenberg–Marquardt at one level from T (see the module docstring). Two sets of residual
    and Jacobian buffers are kept (the accepted linearisation and the trial step) and swapped
    when a step is accepted. Returns (T, H, cost, count, inliers, visible, σ_I, σ_ρ, iterations)."""
    n = points.shape[0]
    r_i, j_i, ok_i = np.zeros(n), np.zeros((n, 6)), np.zeros(n, np.bool_)
    r_d, j_d, ok_d = np.zeros(n), np.zeros((n, 6)), np.zeros(n, np.bool_)
    t_r_i, t_j_i, t_ok_i = np.zeros(n), np.zeros((n, 6)), np.zeros(n, np.bool_)
    t_r_d, t_j_d, t_ok_d = np.zeros(n), np.zeros((n, 6)), np.zeros(n, np.bool_)
    visible, _ = linearise(points, ref_gray, T, fx, fy, cx, cy, gray, rho, edge_ratio, 0.0, 0.0, nu, r_i, j_i, ok_i, r_d, j_d, ok_d)
    s_i = _scale(r_i, ok_i, photometric, nu, 0.0, 20, min_s_i)
    s_d = _scale(r_d, ok_d, geometric, nu, 0.0, 20, min_s_d)
    H, g, cost, count, inliers = _system(r_i, j_i, ok_i, s_i, r_d, j_d, ok_d, s_d, nu)
    lam = 1e-4
    iterations = 0
    A = np.empty((6, 6))
    for _ in range(budget):
        if count < 6:
            break
        iterations += 1
        for a in range(6):
            for b in range(6):
                A[a, b] = H[a, b]
            A[a, a] += lam * H[a, a]
        delta, solved = _solve_spd(A, g)
        if not solved:
            break
        T_new = se3_exp(-delta) @ T
        visible_new, cost_new = linearise(
            points, ref_gray, T_new, fx, fy, cx, cy, gray, rho, edge_ratio, s_i, s_d, nu, t_r_i, t_j_i, t_ok_i, t_r_d, t_j_d, t_ok_d
        )
        if cost_new <= cost:
            T, visible = T_new, visible_new
            r_i, t_r_i = t_r_i, r_i
            j_i, t_j_i = t_j_i, j_i
            ok_i, t_ok_i = t_ok_i, ok_i
            r_d, t_r_d = t_r_d, r_d
            j_d, t_j_d = t_j_d, j_d
            ok_d, t_ok_d = t_ok_d, ok_d
            lam = max(lam * 0.5, 1e-7)
            s_i = _scale(r_i, ok_i, photometric, nu, s_i, 1, min_s_i)
            s_d = _scale(r_d, ok_d, geometric, nu, s_d, 1, min_s_d)
            H, g, cost, count, inliers = _system(r_i, j_i, ok_i, s_i, r_d, j_d, ok_d, s_d, nu)
            if np.max(np.abs(delta)) < min_step:
                break
        else:
            lam *= 4.0
            if lam > 1e4:
                break
    return T, H, cost, count, inliers, visible, s_i, s_d, iterations


def align(keyframe: list[KeyLevel], pyramid: list, T_init: np.ndarray, settings: SolverSettings) -> Alignment:
    """Estimate T_cur_key aligning the keyframe's points (per level) onto the current ``pyramid``
    (list of :class:`pyramid.Level`), starting from ``T_init``; see the module docstring."""
    T = np.array(T_init, dtype=np.float64)
    total_iterations = 0
    top = min(len(keyframe), len(pyramid)) - 1
    result = None
    for lvl in range(top, settings.finest_level - 1, -1):
        key, level = keyframe[lvl], pyramid[lvl]
        n = key.points.shape[0]
        if n < 6:
            continue
        K = level.intrinsics
        budget = settings.iterations[min(top - lvl, len(settings.iterations) - 1)]
        T, H, cost, count, inliers, visible, s_i, s_d, iterations = _align_level(
            key.points, key.gray, T, K.fx, K.fy, K.cx, K.cy, level.gray, level.inv_depth, settings.edge_ratio, settings.nu,
            budget, settings.min_step, settings.photometric, settings.geometric,
            settings.min_sigma_intensity, settings.min_sigma_inverse_depth,
        )
        total_iterations += iterations
        result = Alignment(
            T_cur_key=T,
            hessian=H,
            cost=cost / max(count, 1),
            overlap=visible / n,
            inlier_ratio=inliers / max((settings.photometric + settings.geometric) * visible, 1),
            valid=count,
            sigma_intensity=s_i,
            sigma_inverse_depth=s_d,
            iterations=total_iterations,
        )
    if result is None:
        result = Alignment(T, np.zeros((6, 6)), float("inf"), 0.0, 0.0, 0, 0.0, 0.0, total_iterations)
    return result
