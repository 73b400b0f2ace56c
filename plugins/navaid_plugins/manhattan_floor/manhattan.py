"""Manhattan directions of a frame (helmet paper §3.2).

Steps, with the paper's symbols:

1. Rough candidates from the distribution of the point-cloud normals: the "up" direction is the
   normal cluster nearest the camera's up (−y) or the accelerometer's; vertical-plane normals and
   horizontal image lines vote for the two horizontal directions.
2. Image line segments (OpenCV's LSD) give projection-plane normals l̄_i = (K⁻¹p₁ × K⁻¹p₂)/‖·‖.
   A horizontal line's 3D direction is up × l̄_i; these directions (and the wall normals) are
   clustered by RANSAC on their yaw modulo 90° (exhaustive over the one parameter), which assigns every line to one of the three
   vanishing points v_vp (x, y from the yaw, z from up).
3. Orthogonality is enforced by optimising ω ∈ so(3), R_{k,Abs} = exp([ω]×) R₀, under an L1 loss
   (iteratively reweighted least squares) on d_opt = v_vpᵀ l̄_i, then an L2 refinement on the
   well-conditioned lines only (long, clearly closer to one vanishing point than to the others,
   residual below a few degrees).

Where the paper is vague we chose: the measured floor normal (a RANSAC + least-squares plane) enters
the optimisation as two "pseudo-lines" (vectors orthogonal to it, which z must be orthogonal to),
and so do the vertical-plane normal clusters when a frame has few lines; their weights are
configuration values.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from navaid import Intrinsics

from .so3 import exp_so3

__all__ = ["LineSet", "detect_lines", "ManhattanFit", "fit_manhattan", "horizontal_basis"]

_LSD = None


def _lsd():
    global _LSD
    if _LSD is None:
        _LSD = cv2.createLineSegmentDetector()
    return _LSD


@dataclass
class LineSet:
    """Image line segments: ``normals`` (n, 3) unit projection-plane normals l̄_i in the camera
    frame; ``lengths`` (n,) in full-resolution pixels."""

    normals: np.ndarray
    lengths: np.ndarray


def detect_lines(gray: np.ndarray, intrinsics: Intrinsics, scale: float = 0.5, min_length_px: float = 20.0) -> LineSet:
    """LSD segments of ``gray`` (H×W, float in [0, 1] or uint8) detected at ``scale`` of the
    resolution, kept when at least ``min_length_px`` long (full-resolution pixels)."""
    img = gray if gray.dtype == np.uint8 else np.clip(gray * 255.0, 0, 255).astype(np.uint8)
    if scale != 1.0:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    segs = _lsd().detect(img)[0]
    if segs is None or len(segs) == 0:
        return LineSet(np.zeros((0, 3)), np.zeros(0))
    s = segs.reshape(-1, 4).astype(np.float64)
    s = (s + 0.5) / scale - 0.5
    lengths = np.hypot(s[:, 2] - s[:, 0], s[:, 3] - s[:, 1])
    s, lengths = s[lengths >= min_length_px], lengths[lengths >= min_length_px]
    k = intrinsics
    r1 = np.stack([(s[:, 0] - k.cx) / k.fx, (s[:, 1] - k.cy) / k.fy, np.ones(len(s))], axis=1)
    r2 = np.stack([(s[:, 2] - k.cx) / k.fx, (s[:, 3] - k.cy) / k.fy, np.ones(len(s))], axis=1)
    n = np.cross(r1, r2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return LineSet(n, lengths)


def horizontal_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e1, e2): e1 the camera's forward (+z) projected on the plane ⟂ ``up`` (or its −y when
    looking straight down), e2 = up × e1 (to the left)."""
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])):
        e1 = axis - up * (axis @ up)
        if np.linalg.norm(e1) > 0.2:
            e1 /= np.linalg.norm(e1)
            return e1, np.cross(up, e1)
    raise ValueError("degenerate up vector")


def _yaw_mod90(directions: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    return np.mod(np.arctan2(directions @ e2, directions @ e1), np.pi / 2)


def _circ_diff90(a: np.ndarray, b: float) -> np.ndarray:
    d = np.mod(a - b + np.pi / 4, np.pi / 2) - np.pi / 4
    return np.abs(d)


def consensus_yaw(yaws: np.ndarray, weights: np.ndarray, tol: float) -> float | None:
    """The yaw (mod 90°, rad) with the largest weight of ``yaws`` within ``tol``, refined by the
    weighted circular mean of its inliers; None without votes.

    A RANSAC over the one free parameter made exhaustive: the hypotheses are the centres of bins
    ``tol``/4 wide covering [0°, 90°), each scored by the weight within ± ``tol`` of it (a circular
    running sum over the weighted histogram of the yaws: O(n + bins), no sampling)."""
    if len(yaws) == 0 or weights.sum() <= 0:
        return None
    bins = max(int(np.ceil((np.pi / 2) / (tol / 4))), 4)
    width = (np.pi / 2) / bins
    hist = np.bincount(np.minimum((np.mod(yaws, np.pi / 2) / width).astype(np.intp), bins - 1), weights, bins)
    half = int(round(tol / width))
    padded = np.concatenate([hist[-half:], hist, hist[:half]]) if half else hist
    csum = np.concatenate([[0.0], np.cumsum(padded)])
    score = csum[2 * half + 1 :] - csum[: bins]  # weight within ± half bins of each bin
    best = (int(np.argmax(score)) + 0.5) * width
    for _ in range(2):
        inl = _circ_diff90(yaws, best) < tol
        ang = 4.0 * yaws[inl]  # period π/2 → full circle
        best = np.arctan2((weights[inl] * np.sin(ang)).sum(), (weights[inl] * np.cos(ang)).sum()) / 4.0
    return float(np.mod(best, np.pi / 2))


@dataclass
class ManhattanFit:
    """``R_cam_abs`` (3×3, columns the absolute x, y, z axes in camera coordinates, i.e.
    R_{k,Abs}); ``lines_used`` lines in the final L2 step; ``residual_deg`` their median |d_opt| in
    degrees (None without lines)."""

    R_cam_abs: np.ndarray
    lines_used: int
    residual_deg: float | None


def _pseudo_lines(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors orthogonal to ``normal``: the axis along ``normal`` is orthogonal to both."""
    a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(normal, a)])


def _gauss_newton(R: np.ndarray, lbar: np.ndarray, axis: np.ndarray, weights: np.ndarray, l1: bool, iterations: int) -> np.ndarray:
    """Minimise Σ w_i ρ(v_{axis_i}ᵀ l̄_i) over ω, R ← exp([ω]×) R, with ρ = |·| (IRLS) or (·)²."""
    for _ in range(iterations):
        v = R[:, axis].T  # (n, 3) vanishing direction of each constraint
        r = np.einsum("ij,ij->i", v, lbar)
        J = np.cross(v, lbar)
        w = weights / np.maximum(np.abs(r), 1e-3) if l1 else weights
        H = (J * w[:, None]).T @ J + 1e-6 * np.eye(3) * max(w.sum(), 1.0)
        g = (J * w[:, None]).T @ r
        delta = -np.linalg.solve(H, g)
        R = exp_so3(delta) @ R
        if np.linalg.norm(delta) < 1e-7:
            break
    return R


def fit_manhattan(
    up: np.ndarray,
    lines: LineSet,
    wall_normals: np.ndarray,
    prior: np.ndarray | None,
    up_weight: float = 50.0,
    wall_weight: float = 10.0,
    assign_deg: float = 3.0,
    good_length_px: float = 40.0,
    min_lines: int = 10,
    min_wall_normals: int = 30,
    rough_window_deg: float = 6.0,
    min_yaw_support: float = 1.0,
) -> ManhattanFit:
    """Manhattan rotation from the measured ``up`` (unit, camera frame), the image ``lines`` and
    the normals of vertical planes ``wall_normals`` (m, 3).

    ``prior`` (R_cam_abs or None) picks the yaw's quadrant (the signed axis permutation nearest to
    it); without it, x is the horizontal direction nearest the camera's forward. ``up_weight`` and
    ``wall_weight`` weigh the pseudo-lines of the floor normal and of each wall-normal cluster
    against one 100-px line; ``assign_deg`` is the line-to-vanishing-point threshold.
    The yaw's rough candidate comes from the wall normals (at least ``min_wall_normals``), else
    from the prior; when the lines' consensus (:func:`consensus_yaw`, votes weighted by length²) settles farther than
    ``rough_window_deg`` from it, its winner is kept only on a first estimate (no ``prior``) with
    at least five times the support of the best line cluster near the candidate; otherwise that
    nearby cluster wins (so the many short texture segments of a feature-poor view cannot); without
    lines the rough candidate is the yaw. The wall normals are biased towards the viewing rays by
    the depth noise (it runs along the rays), so beyond that they only constrain the optimisation
    when fewer than ``min_lines`` lines were assigned. With a ``prior`` and neither enough wall
    normals nor a line cluster of at least ``min_yaw_support`` (in (100 px)² length² votes: one
    100-px line) at the chosen yaw, the frame holds no yaw evidence: the prior's yaw is kept (x the
    prior's x made orthogonal to ``up``) rather than letting a few short texture segments move it.
    """
    e1, e2 = horizontal_basis(up)
    tol = np.deg2rad(assign_deg)
    # --- rough yaw candidate (modulo 90°): the vertical-plane normals, else the prior ---
    rough = None
    if len(wall_normals) >= min_wall_normals:
        rough = consensus_yaw(_yaw_mod90(wall_normals, e1, e2), np.ones(len(wall_normals)), tol)
    elif prior is not None:
        px = prior[:, 0] - up * (prior[:, 0] @ up)
        if np.linalg.norm(px) > 1e-6:
            rough = float(_yaw_mod90(px[None, :] / np.linalg.norm(px), e1, e2)[0])
    # --- RANSAC clustering of the horizontal lines' directions up × l̄_i near the candidate ---
    horiz = np.abs(lines.normals @ up) > 0.2
    line_dirs = np.cross(up, lines.normals[horiz])
    norms = np.linalg.norm(line_dirs, axis=1)
    ok = norms > 1e-6
    line_yaws = _yaw_mod90(line_dirs[ok] / norms[ok, None], e1, e2)
    line_w = (lines.lengths[horiz][ok] / 100.0) ** 2  # long structural lines outvote short texture
    yaw = consensus_yaw(line_yaws, line_w, tol) if line_w.sum() >= 1.0 else rough
    if rough is not None and yaw is not None and _circ_diff90(np.array([yaw]), rough)[0] > np.deg2rad(rough_window_deg):
        # the lines' winner disagrees with the rough candidate: keep it only on a first estimate
        # (no prior) and when its consensus is at least five times that of the best line cluster
        # near the candidate
        near = _circ_diff90(line_yaws, rough) < np.deg2rad(rough_window_deg)
        near_yaw = consensus_yaw(line_yaws[near], line_w[near], tol) if line_w[near].sum() >= 1.0 else rough

        def support(y: float) -> float:
            return float(line_w[_circ_diff90(line_yaws, y) < tol].sum())

        if prior is not None or support(yaw) < 5.0 * support(near_yaw):
            yaw = near_yaw
    weak = (
        prior is not None
        and len(wall_normals) < min_wall_normals
        and (yaw is None or float(line_w[_circ_diff90(line_yaws, yaw) < tol].sum()) < min_yaw_support)
    )
    if weak:
        x = prior[:, 0] - up * (prior[:, 0] @ up)
        if np.linalg.norm(x) > 1e-6:
            x /= np.linalg.norm(x)
            return ManhattanFit(R_cam_abs=np.stack([x, np.cross(up, x), up], axis=1), lines_used=0, residual_deg=None)
    if yaw is None:
        if prior is not None:
            x = prior[:, 0] - up * (prior[:, 0] @ up)
            x /= np.linalg.norm(x)
        else:
            x = e1
    else:
        x = np.cos(yaw) * e1 + np.sin(yaw) * e2
    # quadrant: nearest to the prior's x, else to the camera's forward (x_Abs: the user's front)
    ref = e1 if prior is None else prior[:, 0]
    quads = [x, np.cross(up, x), -x, -np.cross(up, x)]
    x = max(quads, key=lambda q: float(q @ ref))
    R = np.stack([x, np.cross(up, x), up], axis=1)
    # --- constraints: lines (assigned to their nearest vanishing point) + pseudo-lines ---
    res = np.abs(lines.normals @ R)  # (n, 3) |d_opt| per axis
    order = np.argsort(res, axis=1)
    best = order[:, 0]
    best_res = np.take_along_axis(res, best[:, None], axis=1)[:, 0]
    second_res = np.take_along_axis(res, order[:, 1:2], axis=1)[:, 0]
    inlier = best_res < np.sin(tol)
    lbar = [lines.normals[inlier]]
    axis = [best[inlier]]
    wts = [lines.lengths[inlier] / 100.0]
    lbar.append(_pseudo_lines(up))
    axis.append(np.array([2, 2]))
    wts.append(np.full(2, up_weight))
    if len(wall_normals) and inlier.sum() < min_lines:
        proj = wall_normals @ R[:, :2]  # (m, 2) cosines to the x and y axes
        j_of = np.argmax(np.abs(proj), axis=1)
        for j in (0, 1):
            sel = (j_of == j) & (np.abs(proj[:, j]) > np.cos(np.deg2rad(10.0)))
            if sel.sum() >= 10:
                m = (wall_normals[sel] * np.sign(proj[sel, j])[:, None]).mean(axis=0)
                lbar.append(_pseudo_lines(m / np.linalg.norm(m)))
                axis.append(np.array([j, j]))
                wts.append(np.full(2, wall_weight))
    L, A, W = np.concatenate(lbar), np.concatenate(axis), np.concatenate(wts)
    R = _gauss_newton(R, L, A, W, l1=True, iterations=10)
    # --- L2 refinement on well-conditioned lines (+ the pseudo-lines) ---
    res = np.abs(lines.normals @ R)
    best_res = res[np.arange(len(res)), best] if len(res) else np.zeros(0)
    good = (
        inlier
        & (lines.lengths >= good_length_px)
        & (best_res < np.sin(tol / 2))
        & (second_res > 2.0 * np.sin(tol))
    )
    n_line = int(good.sum())
    keep = np.concatenate([good[inlier], np.ones(len(A) - int(inlier.sum()), dtype=bool)])
    R = _gauss_newton(R, L[keep], A[keep], W[keep], l1=False, iterations=5)
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    residual = None
    if n_line:
        residual = float(np.rad2deg(np.median(np.arcsin(np.abs(np.einsum("ij,ij->i", R[:, best[good]].T, lines.normals[good]))))))
    return ManhattanFit(R_cam_abs=R, lines_used=n_line, residual_deg=residual)
