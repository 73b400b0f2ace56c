"""Coarse-to-fine Levenberg–Marquardt on SE(3) of the joint photometric + inverse-depth cost.

At each pyramid level, coarsest first, the solver linearises every keyframe point of that level at
the current T = T_cur_key (:func:`residuals.linearise`), re-estimates the Student-t scales σ_I and
σ_ρ, builds the normal equations of both residual kinds and solves (H + λ·diag(H)) δ = −g. The step
T ← exp(δ)·T is kept when the robust cost (at the scales of the linearisation point) went down and λ
is halved; otherwise it is undone and λ quadrupled (Levenberg–Marquardt). A level ends when the step
is below ``min_step`` (rad and m) or after its iteration budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .residuals import linearise, normal_equations, robust_cost, student_t_scale

__all__ = ["se3_exp", "se3_log", "KeyLevel", "Alignment", "SolverSettings", "align"]


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """4×4 transform exp(ξ^) of a twist ξ = (υ, ω): translation part υ (m) first, rotation ω (rad)."""
    v, w = np.asarray(xi[:3], dtype=np.float64), np.asarray(xi[3:], dtype=np.float64)
    theta = float(np.linalg.norm(w))
    W = _skew(w)
    if theta < 1e-8:
        R = np.eye(3) + W
        V = np.eye(3) + 0.5 * W
    else:
        a = np.sin(theta) / theta
        b = (1.0 - np.cos(theta)) / theta**2
        c = (theta - np.sin(theta)) / theta**3
        R = np.eye(3) + a * W + b * W @ W
        V = np.eye(3) + b * W + c * W @ W
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = V @ v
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
    """``iterations`` per level, finest first; ``nu`` Student-t degrees of freedom; ``min_step``
    convergence threshold on |δ| (m and rad); ``edge_ratio`` of the inverse-depth sampler;
    ``finest_level`` the finest level optimised (0 = full resolution); ``photometric`` /
    ``geometric`` switch either residual kind off (for ablations); ``min_sigma_intensity`` and
    ``min_sigma_inverse_depth`` (1/m) floor the Student-t scales at the sensor's noise floor (the
    8-bit quantisation of intensity, 1/(255·√12); a fraction of the Kinect's inverse-depth step
    1/(8·f·b) ≈ 0.003 m⁻¹), so that on near-perfect data the scale does not collapse to 0 and make
    the weights, and the relative weighting of the two residual kinds, degenerate."""

    iterations: tuple[int, ...] = (4, 6, 8, 10, 12)
    nu: float = 5.0
    min_step: float = 1e-5
    edge_ratio: float = 0.1
    finest_level: int = 0
    photometric: bool = True
    geometric: bool = True
    min_sigma_intensity: float = 1.0 / (255.0 * np.sqrt(12.0))
    min_sigma_inverse_depth: float = 1e-3


class _Workspace:
    """Residual and Jacobian buffers for N points; a level keeps two (the accepted linearisation
    and the trial step) and swaps them when a step is accepted."""

    def __init__(self, n: int):
        self.r_i = np.zeros(n)
        self.j_i = np.zeros((n, 6))
        self.ok_i = np.zeros(n, dtype=np.bool_)
        self.r_d = np.zeros(n)
        self.j_d = np.zeros((n, 6))
        self.ok_d = np.zeros(n, dtype=np.bool_)

    def linearise(self, key: KeyLevel, level, T: np.ndarray, edge_ratio: float) -> int:
        K = level.intrinsics
        return linearise(
            key.points, key.gray, T, K.fx, K.fy, K.cx, K.cy, level.gray, level.inv_depth, edge_ratio,
            self.r_i, self.j_i, self.ok_i, self.r_d, self.j_d, self.ok_d,
        )


def _scales(ws: _Workspace, settings: SolverSettings, s_i: float, s_d: float, iterations: int) -> tuple[float, float]:
    """Re-estimated Student-t scales (σ_I, σ_ρ), floored at the sensor's noise floor; 0 for a
    residual kind that is switched off or has no residuals."""
    nu = settings.nu
    s_i = student_t_scale(ws.r_i, ws.ok_i, nu, s_i, iterations) if settings.photometric else 0.0
    s_d = student_t_scale(ws.r_d, ws.ok_d, nu, s_d, iterations) if settings.geometric else 0.0
    if s_i > 0:
        s_i = max(s_i, settings.min_sigma_intensity)
    if s_d > 0:
        s_d = max(s_d, settings.min_sigma_inverse_depth)
    return s_i, s_d


def _system(ws: _Workspace, s_i: float, s_d: float, nu: float):
    H = np.zeros((6, 6))
    g = np.zeros(6)
    cost = 0.0
    count = inliers = 0
    for r, J, ok, s in ((ws.r_i, ws.j_i, ws.ok_i, s_i), (ws.r_d, ws.j_d, ws.ok_d, s_d)):
        if s > 0:
            c, n, k = normal_equations(r, J, ok, s, nu, H, g)
            cost, count, inliers = cost + c, count + n, inliers + k
    return H, g, cost, count, inliers


def _cost(ws: _Workspace, s_i: float, s_d: float, nu: float) -> float:
    cost = 0.0
    if s_i > 0:
        cost += robust_cost(ws.r_i, ws.ok_i, s_i, nu)
    if s_d > 0:
        cost += robust_cost(ws.r_d, ws.ok_d, s_d, nu)
    return cost


def align(keyframe: list[KeyLevel], pyramid: list, T_init: np.ndarray, settings: SolverSettings) -> Alignment:
    """Estimate T_cur_key aligning the keyframe's points (per level) onto the current ``pyramid``
    (list of :class:`pyramid.Level`), starting from ``T_init``; see the module docstring."""
    T = np.array(T_init, dtype=np.float64)
    nu = settings.nu
    total_iterations = 0
    top = min(len(keyframe), len(pyramid)) - 1
    result = None
    for lvl in range(top, settings.finest_level - 1, -1):
        key, level = keyframe[lvl], pyramid[lvl]
        n = key.points.shape[0]
        if n < 6:
            continue
        ws, trial = _Workspace(n), _Workspace(n)
        visible = ws.linearise(key, level, T, settings.edge_ratio)
        s_i, s_d = _scales(ws, settings, 0.0, 0.0, 20)
        H, g, cost, count, inliers = _system(ws, s_i, s_d, nu)
        lam = 1e-4
        budget = settings.iterations[min(lvl, len(settings.iterations) - 1)]
        for _ in range(budget):
            if count < 6:
                break
            total_iterations += 1
            A = H + lam * np.diag(np.diag(H))
            try:
                delta = -np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                break
            T_new = se3_exp(delta) @ T
            visible_new = trial.linearise(key, level, T_new, settings.edge_ratio)
            if _cost(trial, s_i, s_d, nu) <= cost:
                T, visible = T_new, visible_new
                ws, trial = trial, ws
                lam = max(lam * 0.5, 1e-7)
                s_i, s_d = _scales(ws, settings, s_i, s_d, 1)
                H, g, cost, count, inliers = _system(ws, s_i, s_d, nu)
                if np.max(np.abs(delta)) < settings.min_step:
                    break
            else:
                lam *= 4.0
                if lam > 1e4:
                    break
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
