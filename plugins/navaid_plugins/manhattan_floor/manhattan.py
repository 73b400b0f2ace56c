"""Manhattan directions of a frame (helmet paper §3.2).

Steps, with the paper's symbols:

1. Rough candidates from the distribution of the point-cloud normals (:func:`rough_axes`): "up" is
   the normal cluster nearest the camera's up (−y) or the accelerometer's; the yaw of the
   horizontal directions is the consensus of the vertical normals' yaws modulo 90°. The dominant
   planes along these rough axes are segmented and fitted with their precision
   (:mod:`.planes`).
2. Image line segments (OpenCV's LSD) give projection-plane normals l̄_i = (K⁻¹p₁ × K⁻¹p₂)/‖·‖.
   A horizontal line's 3D direction is up × l̄_i; these directions are clustered by RANSAC on
   their yaw modulo 90° (exhaustive over the one parameter), which assigns every line to one of
   the three vanishing points v_vp (x, y from the yaw, z from up).
3. Orthogonality is enforced by optimising ω ∈ so(3), R_{k,Abs} = exp([ω]×) R₀, under an L1 loss
   (iteratively reweighted least squares) on d_opt = v_vpᵀ l̄_i, then an L2 refinement on the
   well-conditioned lines only (long, clearly closer to one vanishing point than to the others,
   residual below a few degrees).

Where the paper is vague we chose: the dominant planes enter both optimisations beside the lines,
each as two "pseudo-lines" (the eigenvectors t₁, t₂ of its normal's covariance, which its Manhattan
axis must be orthogonal to), every residual weighted by its precision 1/σ²: σ² of a plane the
variance of its normal along tᵢ from its inverse-depth fit plus a model term
(``plane_model_deg``²: real walls are not exactly Manhattan); σ of a line ``line_px``/length
(its angle from the LSD support region) plus ``line_model_deg``. Planes seen at grazing
incidence (mean |cos| between the rays and the normal below ``min_cos_incidence``) are left out:
the depth's systematic errors there (mixed pixels, quantisation steps), which the fit's residuals
do not reveal, tilt their normals by a degree or more. A fronto-parallel wall of a few
thousand points has σ ≈ 0.02°, a 100-px line ≈ 0.3°, so where the planes determine the rotation
the lines add nothing: LSD runs (``lines="auto"``) only when the planes leave some rotation
direction with a standard deviation above ``line_gate_deg`` (typically: no wall in view, the yaw
free), or always (``lines="always"``, the paper's scheme). The rough up enters weakly
(``rough_up_deg``) so that a frame without horizontal planes stays defined.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from navaid import Intrinsics

__all__ = ["LineSet", "detect_lines", "merge_collinear", "ManhattanFit", "rough_axes", "fit_manhattan", "horizontal_basis", "consensus_yaw"]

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


def detect_lines(image: np.ndarray, intrinsics: Intrinsics, scale: float = 0.5, min_length_px: float = 20.0) -> LineSet:
    """LSD segments of ``image`` detected at ``scale`` of the resolution, parts of one line joined
    (:func:`merge_collinear`), kept when at least ``min_length_px`` long (full-resolution pixels).

    ``image`` is gray (H×W, float in [0, 1] or uint8) or RGB (H×W×3 uint8). In colour, LSD runs on
    each channel of CIE L*a*b*: the foot of a blue wall on a grey floor of the same luminance is
    invisible in gray but a strong edge in b* (our addition; the paper's LSD runs on gray)."""
    img = image if image.dtype == np.uint8 else np.clip(image * 255.0, 0, 255).astype(np.uint8)
    if scale != 1.0:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    channels = [img] if img.ndim == 2 else list(cv2.split(cv2.cvtColor(img, cv2.COLOR_RGB2LAB)))
    found = [seg for seg in (_lsd().detect(np.ascontiguousarray(ch))[0] for ch in channels) if seg is not None and len(seg)]
    if not found:
        return LineSet(np.zeros((0, 3)), np.zeros(0))
    s = np.concatenate([seg.reshape(-1, 4) for seg in found]).astype(np.float64)
    s = (s + 0.5) / scale - 0.5
    s, lengths = merge_collinear(s)
    s, lengths = s[lengths >= min_length_px], lengths[lengths >= min_length_px]
    k = intrinsics
    r1 = np.stack([(s[:, 0] - k.cx) / k.fx, (s[:, 1] - k.cy) / k.fy, np.ones(len(s))], axis=1)
    r2 = np.stack([(s[:, 2] - k.cx) / k.fx, (s[:, 3] - k.cy) / k.fy, np.ones(len(s))], axis=1)
    n = _cross(r1, r2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return LineSet(n, lengths)


def merge_collinear(segments: np.ndarray, max_offset_px: float = 1.5, max_angle_deg: float = 2.0,
                    max_gap_px: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """Join the image segments (n, 4: x1, y1, x2, y2 px) that lie on one image line; returns the
    joined segments (m, 4) and their lengths (m,), each the length its parts cover (px; the same
    edge found in several channels counts once).

    LSD breaks a long edge on a textured surface (the foot of a wall on a mottled floor) into
    short pieces, which then weigh no more than the texture's own short segments; joined, the
    edge weighs as the long line it is. Two segments are parts of one line when their directions
    differ by at most ``max_angle_deg``, each one's end points lie within ``max_offset_px`` of the
    other's line, and the gap between them along it is at most ``max_gap_px``; parts chain
    (connected components). A joined segment runs along the total-least-squares line of its
    parts' end points (weighted by their lengths) between their extreme projections. Our
    addition: the paper uses LSD's segments as they come."""
    n = len(segments)
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    if n < 2:
        return segments, lengths
    p0, p1 = segments[:, :2], segments[:, 2:]
    d = (p1 - p0) / np.maximum(lengths, 1e-9)[:, None]
    nrm = np.stack([-d[:, 1], d[:, 0]], axis=1)
    i, j = _parallel_pairs(np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi), np.deg2rad(max_angle_deg))

    def near(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # b's end points on a's line
        return ((np.abs(np.einsum("ij,ij->i", p0[b] - p0[a], nrm[a])) <= max_offset_px)
                & (np.abs(np.einsum("ij,ij->i", p1[b] - p0[a], nrm[a])) <= max_offset_px))

    ok = near(i, j) & near(j, i)
    i, j = i[ok], j[ok]
    # the gap along i's direction between the two segments' extents
    tj = np.stack([np.einsum("ij,ij->i", p0[j] - p0[i], d[i]), np.einsum("ij,ij->i", p1[j] - p0[i], d[i])], axis=1)
    gap = np.maximum(tj.min(axis=1) - lengths[i], -tj.max(axis=1))
    i, j = i[gap <= max_gap_px], j[gap <= max_gap_px]
    if len(i) == 0:
        return segments, lengths
    _, label = connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)), directed=False)
    size = np.bincount(label)
    single = size[label] == 1
    out, out_len = [segments[single]], [lengths[single]]
    for g in np.flatnonzero(size > 1):
        members = np.flatnonzero(label == g)
        pts = np.concatenate([p0[members], p1[members]])
        w = np.concatenate([lengths[members], lengths[members]])
        centre = (w[:, None] * pts).sum(axis=0) / w.sum()
        q = pts - centre
        sxx, syy, sxy = (w * q[:, 0] ** 2).sum(), (w * q[:, 1] ** 2).sum(), (w * q[:, 0] * q[:, 1]).sum()
        angle = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # the weighted points' principal direction
        direction = np.array([np.cos(angle), np.sin(angle)])
        t = q @ direction
        out.append(np.concatenate([centre + t.min() * direction, centre + t.max() * direction])[None])
        out_len.append([_covered_length(np.sort(t.reshape(2, -1).T, axis=1))])
    return np.concatenate(out), np.concatenate(out_len)


def _parallel_pairs(theta: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The index pairs (i, j), i ≠ j, once each, of the directions ``theta`` (rad, in [0, π))
    within ``tol`` of each other (modulo π), from the sorted directions."""
    order = np.argsort(theta)
    ts = theta[order]
    n = len(ts)
    ext = np.concatenate([ts, ts + np.pi])  # the wrap: directions near π meet those near 0
    stop = np.minimum(np.searchsorted(ext, ts + tol, side="right"), np.arange(n) + n)
    count = stop - np.arange(n) - 1
    a = np.repeat(np.arange(n), count)
    b = (a + 1 + np.arange(len(a)) - np.repeat(np.cumsum(count) - count, count)) % n
    return order[a], order[b]


def _covered_length(intervals: np.ndarray) -> float:
    """Length of the union of the intervals (k, 2: start ≤ end) on a line."""
    intervals = intervals[np.argsort(intervals[:, 0])]
    total, start, end = 0.0, intervals[0, 0], intervals[0, 1]
    for a, b in intervals[1:]:
        if a > end:
            total += end - start
            start, end = a, b
        else:
            end = max(end, b)
    return float(total + end - start)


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
    R_{k,Abs}); ``planes_used`` planes and ``lines_used`` lines in the final L2 step;
    ``lines_detected`` whether LSD ran; ``sigma_deg`` the largest standard deviation of the
    rotation (deg) implied by the final step's weights; ``residual_deg`` the lines' median
    |d_opt| in degrees (None without lines)."""

    R_cam_abs: np.ndarray
    planes_used: int
    lines_used: int
    lines_detected: bool
    sigma_deg: float
    residual_deg: float | None


def _pseudo_lines(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors orthogonal to ``normal``: the axis along ``normal`` is orthogonal to both."""
    a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(normal, a)])


def _labelled(up: np.ndarray, x: np.ndarray, prior: np.ndarray | None) -> np.ndarray:
    """R_cam_abs with z = ``up`` and x the one of the four horizontal Manhattan directions
    (``x`` turned by multiples of 90°) nearest the prior's x, else the camera's forward
    (x_Abs: the user's front)."""
    ref = horizontal_basis(up)[0] if prior is None else prior[:, 0]
    quads = [x, np.cross(up, x), -x, -np.cross(up, x)]
    x = max(quads, key=lambda q: float(q @ ref))
    return np.stack([x, np.cross(up, x), up], axis=1)


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    h = v - up * (v @ up)
    n = np.linalg.norm(h)
    return None if n < 1e-6 else h / n


def rough_axes(
    up: np.ndarray, normals: np.ndarray, prior: np.ndarray | None, tol_deg: float = 3.0, min_normals: int = 30,
    vertical_deg: float = 10.0, max_normals: int = 4096,
) -> tuple[np.ndarray, bool]:
    """Rough R_cam_abs from the measured ``up`` and the local ``normals`` (m, 3): the yaw modulo 90°
    with the most vertical-surface normals (those within ``vertical_deg`` of horizontal) within
    ``tol_deg`` (:func:`consensus_yaw`), labelled by ``prior`` (:func:`_labelled`); without
    ``min_normals`` such normals the prior's yaw (or the camera's forward). Also returns whether
    the normals gave the yaw. At most about ``max_normals`` normals are used (a regular
    subsample)."""
    e1, e2 = horizontal_basis(up)
    step = max(1, len(normals) // max_normals)  # a regular subsample: the consensus needs no more
    vertical = normals[::step][np.abs(normals[::step] @ up) < np.sin(np.deg2rad(vertical_deg))]
    if len(vertical) >= min_normals:
        yaw = consensus_yaw(_yaw_mod90(vertical, e1, e2), np.ones(len(vertical)), np.deg2rad(tol_deg))
        if yaw is not None:
            return _labelled(up, np.cos(yaw) * e1 + np.sin(yaw) * e2, prior), True
    x = None if prior is None else _horizontal(prior[:, 0], up)
    return _labelled(up, e1 if x is None else x, prior), False


@numba.njit(cache=True, nogil=True)
def _gauss_newton(R: np.ndarray, lbar: np.ndarray, axis: np.ndarray, weights: np.ndarray, l1: bool, iterations: int) -> np.ndarray:
    """Minimise Σ w_i ρ(v_{axis_i}ᵀ l̄_i) over ω, R ← exp([ω]×) R, with ρ = |·| (IRLS) or (·)²
    (numba, nogil): r_i = v·l̄_i has the Jacobian v × l̄_i with respect to ω."""
    R = R.copy()
    for _ in range(iterations):
        H = np.zeros((3, 3))
        g = np.zeros(3)
        wsum = 0.0
        for i in range(len(axis)):
            k = axis[i]
            v0, v1, v2 = R[0, k], R[1, k], R[2, k]
            l0, l1_, l2 = lbar[i, 0], lbar[i, 1], lbar[i, 2]
            r = v0 * l0 + v1 * l1_ + v2 * l2
            J = np.array([v1 * l2 - v2 * l1_, v2 * l0 - v0 * l2, v0 * l1_ - v1 * l0])
            w = weights[i] / max(abs(r), 1e-4) if l1 else weights[i]
            H += w * np.outer(J, J)
            g += (w * r) * J
            wsum += w
        H += 1e-9 * max(wsum, 1.0) * np.eye(3)
        delta = -np.linalg.solve(H, g)
        theta = np.sqrt(delta @ delta)
        K = np.array([[0.0, -delta[2], delta[1]], [delta[2], 0.0, -delta[0]], [-delta[1], delta[0], 0.0]])
        if theta < 1e-9:
            E = np.eye(3) + K
        else:
            E = np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * (K @ K)
        R = E @ R
        if theta < 1e-8:
            break
    return R


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (or a (3,) with an (n, 3))."""
    a, b = np.broadcast_arrays(a, b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _covariance(R: np.ndarray, lbar: np.ndarray, axis: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Covariance (rad², 3×3) of ω at ``R`` for the L2 problem with these weights (1/σ²); huge
    along directions no constraint sees."""
    J = _cross(R[:, axis].T, lbar)
    H = (J * weights[:, None]).T @ J
    evals, evecs = np.linalg.eigh(H)
    return (evecs / np.maximum(evals, 1e-12)) @ evecs.T


@dataclass
class _Rows:
    """Constraints v_{axis}ᵀ l̄ = 0 with weights 1/σ²."""

    lbar: np.ndarray
    axis: np.ndarray
    weight: np.ndarray

    @staticmethod
    def join(*rows: _Rows) -> _Rows:
        return _Rows(np.ascontiguousarray(np.concatenate([r.lbar for r in rows]).reshape(-1, 3), dtype=np.float64),
                     np.concatenate([r.axis for r in rows]).astype(np.int64), np.concatenate([r.weight for r in rows]).astype(np.float64))

    def solve(self, R: np.ndarray, l1: bool, iterations: int) -> np.ndarray:
        """:func:`_gauss_newton` from ``R`` on these rows (C-contiguous float64 arrays, so that
        the compiled kernel has one signature)."""
        return _gauss_newton(np.ascontiguousarray(R, dtype=np.float64), self.lbar, self.axis, self.weight, l1, iterations)


def _plane_rows(planes, R: np.ndarray, assign_cos: float, model_var: float) -> _Rows:
    """Two rows per plane whose normal is within the assignment angle (``assign_cos``) of an
    axis of ``R``: the eigenvectors of its normal covariance across the normal, weighted
    1/(variance + ``model_var``)."""
    if planes:
        c = np.abs(np.stack([p.normal for p in planes]) @ R)
        k = np.argmax(c, axis=1)
        used = [i for i in range(len(planes)) if c[i, k[i]] >= assign_cos]
        if used:
            return _Rows(np.concatenate([planes[i].tangents for i in used]), np.repeat(k[used], 2),
                         np.concatenate([1.0 / (planes[i].tangent_var + model_var) for i in used]))
    return _Rows(np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0))


def _plane_angle(p, R: np.ndarray) -> float:
    return float(np.arccos(np.clip(np.max(np.abs(p.normal @ R)), -1.0, 1.0)))


def _line_yaw(up: np.ndarray, lines: LineSet, rough: float | None, anchored: bool, tol: float,
              rough_window_deg: float, min_yaw_support: float, background_ratio: float = 8.0) -> float | None:
    """The yaw (mod 90°, rad, in :func:`horizontal_basis` of ``up``) of the horizontal lines'
    directions up × l̄_i by consensus (votes weighted by (length/100 px)²), within
    ``rough_window_deg`` of ``rough`` (the prior's yaw, or the planes' own) unless the yaw is not
    ``anchored`` (a first estimate with no prior and planes that leave the yaw free) and a cluster
    has five times the support of the best one near ``rough``. None when the frame's lines hold
    no yaw evidence: an ``anchored`` yaw's chosen cluster has less than ``min_yaw_support`` (one
    100-px line); a yaw not anchored needs that and ``background_ratio`` times the median support
    of the 3° windows over all yaws (a texture's short segments lie at every yaw: on wall-ahead
    seed 100, whose first frames' depth sees only the floor and whose walls' foot LSD misses, 54
    segments of ≤ 60 px gave a cluster 18° off of 4.8× that median; of the 40 first frames of
    seeds 0–199 of the built-in scenes whose yaw comes from lines alone, 35 stand out 8.3–210×,
    each within 1.04°)."""
    e1, e2 = horizontal_basis(up)
    horiz = np.abs(lines.normals @ up) > 0.2
    line_dirs = _cross(up, lines.normals[horiz])
    norms = np.linalg.norm(line_dirs, axis=1)
    ok = norms > 1e-6
    line_yaws = _yaw_mod90(line_dirs[ok] / norms[ok, None], e1, e2)
    line_w = (lines.lengths[horiz][ok] / 100.0) ** 2  # long structural lines outvote short texture

    def support(y: float) -> float:
        return float(line_w[_circ_diff90(line_yaws, y) < tol].sum())

    yaw = consensus_yaw(line_yaws, line_w, tol) if line_w.sum() >= 1.0 else None
    if rough is not None and yaw is not None and _circ_diff90(np.array([yaw]), rough)[0] > np.deg2rad(rough_window_deg):
        near = _circ_diff90(line_yaws, rough) < np.deg2rad(rough_window_deg)
        near_yaw = consensus_yaw(line_yaws[near], line_w[near], tol) if line_w[near].sum() >= 1.0 else None
        if anchored or near_yaw is None or support(yaw) < 5.0 * support(near_yaw):
            yaw = near_yaw
    if yaw is None or (anchored and support(yaw) < min_yaw_support):
        return None
    if not anchored:
        background = float(np.median([support(y) for y in np.arange(0.0, np.pi / 2, tol)]))
        if support(yaw) < max(min_yaw_support, background_ratio * background):
            return None
    return yaw


def fit_manhattan(
    up: np.ndarray,
    R_rough: np.ndarray,
    planes: list,
    detect: Callable[[], LineSet] | None,
    prior: np.ndarray | None,
    lines: str = "auto",
    line_gate_deg: float = 0.5,
    assign_deg: float = 3.0,
    plane_assign_deg: float = 10.0,
    plane_inlier_deg: float = 1.0,
    plane_model_deg: float = 0.1,
    min_cos_incidence: float = 0.25,
    line_px: float = 0.5,
    line_model_deg: float = 0.2,
    rough_up_deg: float = 5.0,
    good_length_px: float = 40.0,
    rough_window_deg: float = 6.0,
    min_yaw_support: float = 1.0,
    planes_yaw_deg: float = 5.0,
    prior_sigma_deg: float = 0.0,
) -> ManhattanFit:
    """Manhattan rotation from the rough ``up`` and axes ``R_rough`` (:func:`rough_axes`), the
    dominant ``planes`` (:class:`.planes.PlaneFit`) and, when needed, the image lines returned by
    ``detect`` (see the module docstring for the weights and ``lines`` / ``line_gate_deg``;
    ``detect`` None: planes only).

    ``prior`` (R_cam_abs or None) labels the axes (the quadrant nearest it); ``assign_deg`` is the
    line-to-vanishing-point threshold on |d_opt|, ``plane_assign_deg`` the plane-to-axis one, and a
    plane stays in the L2 step when within ``plane_inlier_deg`` (or 3σ) of its axis after the L1
    step. When the planes leave the yaw uncertain (σ above ``line_gate_deg``), the lines' yaw
    consensus (:func:`_line_yaw`) picks it near the prior's; without a prior (or with one whose
    ``prior_sigma_deg`` exceeds ``planes_yaw_deg``: a first frame's yaw that nothing fixed, which
    then only labels the axes), near the planes' own when they bound it (σ ≤ ``planes_yaw_deg``:
    a side wall of a few dozen points seen at an angle), within 3σ of it (at least
    ``rough_window_deg``). With such a reference and no line cluster of at least
    ``min_yaw_support`` ((100 px)² length² votes) the reference's yaw is kept rather than letting
    a few short texture segments move it (wall-ahead seed 52's first frames: a plaster wall's
    texture gave 88 segments of ≤ 40 px spread over every yaw, whose densest cluster was 26.6°
    off the side wall's yaw). A yaw from the lines alone (no reference) is taken only when the
    fit with them leaves it within ``line_gate_deg`` (σ of the yaw); otherwise the result is the
    prior's or the camera's front with the planes' σ, as when the lines hold no evidence
    (stairs-up seed 154: ~10 nearly image-horizontal stair-nosing lines, 1 px of slope over 57 px
    for 1°, gave yaws 3–5° off with σ 0.7–1.1°, each frame again)."""
    tol = np.deg2rad(assign_deg)
    planes = [p for p in planes if p.cos_incidence >= min_cos_incidence]
    model_var = np.deg2rad(plane_model_deg) ** 2
    up_rows = _Rows(_pseudo_lines(up), np.array([2, 2]), np.full(2, 1.0 / np.deg2rad(rough_up_deg) ** 2))
    assign_cos = np.cos(np.deg2rad(plane_assign_deg))

    def l1_step(R: np.ndarray, *extra: _Rows) -> np.ndarray:
        """L1 on every plane (and ``extra`` rows): a few disagreeing ones barely move it."""
        return _Rows.join(_plane_rows(planes, R, assign_cos, model_var), up_rows, *extra).solve(R, True, 10)

    def inliers(R: np.ndarray) -> list:
        out = []
        for p in planes:
            s = np.sqrt(p.tangent_var[-1] + model_var)
            if _plane_angle(p, R) < max(np.deg2rad(plane_inlier_deg), 3.0 * s):
                out.append(p)
        return out

    # --- planes only: L1 (twice: the planes are re-assigned to the axes it moved), then L2 on
    # the planes that agree ---
    R = l1_step(l1_step(R_rough))
    rows = _plane_rows(inliers(R), R, assign_cos, model_var)
    allrows = _Rows.join(rows, up_rows)
    R = allrows.solve(R, False, 5)
    cov = _covariance(R, allrows.lbar, allrows.axis, allrows.weight)
    sigma = float(np.sqrt(np.linalg.eigvalsh(cov)[-1]))
    gate = np.deg2rad(line_gate_deg)
    if detect is None or (lines != "always" and sigma <= gate):
        return ManhattanFit(R_cam_abs=_orthonormal(R), planes_used=len(rows.axis) // 2, lines_used=0, lines_detected=False,
                            sigma_deg=float(np.rad2deg(sigma)), residual_deg=None)
    ls = detect()
    z = R[:, 2]
    yaw_sigma = float(np.sqrt(z @ cov @ z))
    unknown_yaw_fit = None  # with a yaw from the lines alone: the planes' result to fall back on
    if yaw_sigma > gate:
        e1, e2 = horizontal_basis(z)
        x_prior = None if prior is None else _horizontal(prior[:, 0], z)
        prior_yaw = x_prior is not None and prior_sigma_deg <= planes_yaw_deg
        planes_bound = not prior_yaw and yaw_sigma <= np.deg2rad(planes_yaw_deg)
        x_ref = _horizontal(R[:, 0], z) if planes_bound else x_prior if prior_yaw else None
        rough = None if x_ref is None else float(_yaw_mod90(x_ref[None, :], e1, e2)[0])
        window = max(rough_window_deg, 3.0 * np.rad2deg(yaw_sigma)) if planes_bound else rough_window_deg
        yaw = _line_yaw(z, ls, rough, x_ref is not None, tol, window, min_yaw_support)
        # no yaw from the lines: the planes' fit with the reference's, the prior's or the camera's front yaw
        x_keep = x_ref if x_ref is not None else x_prior if x_prior is not None else e1
        planes_only = ManhattanFit(R_cam_abs=_labelled(z, x_keep, prior), planes_used=len(rows.axis) // 2, lines_used=0,
                                   lines_detected=True, sigma_deg=float(np.rad2deg(sigma)), residual_deg=None)
        if yaw is None:  # no yaw evidence in the lines
            return planes_only
        R = _labelled(z, np.cos(yaw) * e1 + np.sin(yaw) * e2, prior)
        unknown_yaw_fit = planes_only if x_ref is None else None
    # --- lines assigned to their nearest vanishing point, with the planes: L1 then L2 ---
    res = np.abs(ls.normals @ R)  # (n, 3) |d_opt| per axis
    order = np.argsort(res, axis=1)
    best = order[:, 0]
    best_res = np.take_along_axis(res, best[:, None], axis=1)[:, 0]
    second_res = np.take_along_axis(res, order[:, 1:2], axis=1)[:, 0]
    inlier = best_res < np.sin(tol)
    sig2 = (line_px / np.maximum(ls.lengths, 1.0)) ** 2 + np.deg2rad(line_model_deg) ** 2
    line_rows = _Rows(ls.normals[inlier], best[inlier], 1.0 / sig2[inlier])
    R = l1_step(R, line_rows)
    res = np.abs(ls.normals @ R)
    best_res = res[np.arange(len(res)), best] if len(res) else np.zeros(0)
    good = inlier & (ls.lengths >= good_length_px) & (best_res < np.sin(tol / 2)) & (second_res > 2.0 * np.sin(tol))
    rows = _plane_rows(inliers(R), R, assign_cos, model_var)
    allrows = _Rows.join(rows, up_rows, _Rows(ls.normals[good], best[good], 1.0 / sig2[good]))
    R = _orthonormal(allrows.solve(R, False, 5))
    cov = _covariance(R, allrows.lbar, allrows.axis, allrows.weight)
    if unknown_yaw_fit is not None and np.sqrt(R[:, 2] @ cov @ R[:, 2]) > gate:  # not known: as if no evidence
        return unknown_yaw_fit
    n_line = int(good.sum())
    residual = None
    if n_line:
        residual = float(np.rad2deg(np.median(np.arcsin(np.abs(np.einsum("ij,ij->i", R[:, best[good]].T, ls.normals[good]))))))
    return ManhattanFit(R_cam_abs=R, planes_used=len(rows.axis) // 2, lines_used=n_line, lines_detected=True,
                        sigma_deg=float(np.rad2deg(np.sqrt(np.linalg.eigvalsh(cov)[-1]))), residual_deg=residual)


def _orthonormal(R: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(R)
    return u @ vt
