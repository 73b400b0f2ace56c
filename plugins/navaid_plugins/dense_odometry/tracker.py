"""Keyframe-to-frame tracking: motion prior, alignment, tracking-loss detection, keyframe switching.

Each frame is aligned to the current keyframe (:func:`solver.align`), starting from a prediction:
the constant-velocity model T_last_cur = exp(ξ̇·Δt) (ξ̇ the twist rate of the last tracked motion,
Δt from the timestamps), with its rotation replaced by the integrated gyro when the frame carries
gyro samples. The result is rejected as a tracking loss when

* ``overlap``: too few keyframe points project into the image,
* ``inliers``: too few residuals lie within 3σ (or too few are valid at all),
* ``residual``: the Student-t scale of a residual kind is beyond what a tracked frame shows
  (the scales adapt to any residuals, so a garbage frame can look "inlying" at its own scale),
* ``degenerate``: the normal equations are ill-conditioned (smallest/largest eigenvalue),
* ``jump``: the estimate departs from the prediction by more than a hand-held camera can move
  between two frames,
* ``no-data``: the frame has almost no valid depth.

A lost frame's pose is the prediction (marked ``ok=False``); the velocity is kept for
``max_extrapolated`` lost frames, then zeroed. The next good frame is tracked against the same
keyframe from the extrapolated pose, so the trajectory continues without a jump; after
``relocalise_after`` consecutive losses the next usable frame becomes the keyframe at the
extrapolated pose (the trajectory continues from there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .keyframe import KeyframePolicy, make_keyframe
from .pyramid import Level
from .solver import Alignment, KeyLevel, SolverSettings, align, se3_exp, se3_log

__all__ = ["LossCriteria", "TrackerSettings", "TrackResult", "DenseTracker", "ROTATION_FIRST"]

#: reorders a (υ, ω) 6-vector / matrix into (ω, υ) (navaid's rotation-first convention).
ROTATION_FIRST = np.array([3, 4, 5, 0, 1, 2])


@dataclass(frozen=True)
class LossCriteria:
    """Thresholds of tracking loss (see the module docstring): ``min_overlap`` and
    ``min_inlier_ratio`` fractions (0–1), ``min_valid`` residuals (count), ``min_condition``
    smallest/largest eigenvalue of the normal equations (scale-free), ``max_sigma_intensity``
    (intensity units) and ``max_sigma_inverse_depth`` (1/m) Student-t scales (about twice the
    largest seen while tracking TUM fr1/rpy, 0.12 and 0.05), ``max_jump_rotation`` (rad)
    and ``max_jump_translation`` (m) from the prediction, ``min_valid_depth`` fraction of pixels."""

    min_overlap: float = 0.3
    min_inlier_ratio: float = 0.5
    min_valid: int = 200
    max_sigma_intensity: float = 0.25
    max_sigma_inverse_depth: float = 0.15
    min_condition: float = 1e-7
    max_jump_rotation: float = np.radians(15.0)
    max_jump_translation: float = 0.15
    min_valid_depth: float = 0.05


@dataclass(frozen=True)
class TrackerSettings:
    """``max_points`` per pyramid level (finest first), the solver's and the keyframe policy's
    settings, loss criteria, and the extrapolation limits (frames)."""

    max_points: tuple[int, ...] = (6000, 6000, 6000, 3000, 1200)
    solver: SolverSettings = field(default_factory=SolverSettings)
    keyframe: KeyframePolicy = field(default_factory=KeyframePolicy)
    loss: LossCriteria = field(default_factory=LossCriteria)
    gradient_share: float = 0.5
    skip_depth_edges: bool = False
    max_extrapolated: int = 3
    relocalise_after: int = 5


@dataclass
class TrackResult:
    """One frame's outcome: ``pose`` T_odom_cur; ``ok`` False when lost (``reason`` why);
    ``information`` 6×6, rotation first (zero when not measured); ``keyframe`` True when this frame
    became the keyframe (``keyframe_reason``); ``alignment`` the solver's result (None if not run)."""

    pose: np.ndarray
    ok: bool
    reason: str
    information: np.ndarray
    keyframe: bool
    keyframe_reason: str = ""
    alignment: Alignment | None = None


def _angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


class DenseTracker:
    """Tracks a stream of pyramids (one per frame, see :func:`pyramid.build_pyramid`)."""

    def __init__(self, settings: TrackerSettings | None = None):
        self.settings = settings or TrackerSettings()
        self.keyframe: list[KeyLevel] | None = None
        self.T_odom_key = np.eye(4)
        self.T_odom_last = np.eye(4)
        self.velocity = np.zeros(6)  # twist rate (υ m/s, ω rad/s) of T_last_cur
        self.last_timestamp: float | None = None
        self.lost_in_a_row = 0
        self.keyframes = 0

    def _usable(self, pyramid: list[Level]) -> bool:
        return float(np.mean(pyramid[0].inv_depth > 0)) >= self.settings.loss.min_valid_depth

    def _take_keyframe(self, pyramid: list[Level], T_odom_cur: np.ndarray) -> None:
        edges = self.settings.solver.edge_ratio if self.settings.skip_depth_edges else 0.0
        self.keyframe = make_keyframe(pyramid, self.settings.max_points, self.settings.gradient_share, edges)
        self.T_odom_key = T_odom_cur.copy()
        self.keyframes += 1

    def predict(self, timestamp: float, gyro_rotation: np.ndarray | None = None) -> np.ndarray:
        """T_odom_cur predicted from the last pose by the motion prior (``gyro_rotation``:
        R_last_cur from the integrated gyro, or None)."""
        dt = 0.0 if self.last_timestamp is None else max(timestamp - self.last_timestamp, 0.0)
        motion = se3_exp(self.velocity * dt)
        if gyro_rotation is not None:
            motion[:3, :3] = gyro_rotation
        return self.T_odom_last @ motion

    def _loss_reason(self, a: Alignment, T_odom_cur: np.ndarray, T_odom_pred: np.ndarray) -> str:
        c = self.settings.loss
        if a.overlap < c.min_overlap:
            return "overlap"
        if a.valid < c.min_valid or a.inlier_ratio < c.min_inlier_ratio:
            return "inliers"
        if a.sigma_intensity > c.max_sigma_intensity or a.sigma_inverse_depth > c.max_sigma_inverse_depth:
            return "residual"
        eig = np.linalg.eigvalsh(a.hessian)
        if not np.all(np.isfinite(eig)) or eig[-1] <= 0 or eig[0] / eig[-1] < c.min_condition:
            return "degenerate"
        jump = np.linalg.inv(T_odom_pred) @ T_odom_cur
        if _angle(jump[:3, :3]) > c.max_jump_rotation or np.linalg.norm(jump[:3, 3]) > c.max_jump_translation:
            return "jump"
        return ""

    def track(self, pyramid: list[Level], timestamp: float, gyro_rotation: np.ndarray | None = None) -> TrackResult:
        """Estimate this frame's pose (see the module docstring)."""
        T_pred = self.predict(timestamp, gyro_rotation)
        usable = self._usable(pyramid)
        if self.keyframe is None:
            if not usable:
                return self._lost(T_pred, timestamp, "no-data", None)
            self._take_keyframe(pyramid, T_pred)
            self._accept(T_pred, timestamp)
            return TrackResult(T_pred, True, "", np.zeros((6, 6)), True, "first")
        if not usable:
            return self._lost(T_pred, timestamp, "no-data", None)
        a = align(self.keyframe, pyramid, np.linalg.inv(T_pred) @ self.T_odom_key, self.settings.solver)
        T_cur = self.T_odom_key @ np.linalg.inv(a.T_cur_key)
        reason = self._loss_reason(a, T_cur, T_pred)
        if reason:
            result = self._lost(T_pred, timestamp, reason, a)
            if self.lost_in_a_row >= self.settings.relocalise_after:
                self._take_keyframe(pyramid, T_pred)
                result.keyframe, result.keyframe_reason = True, "relocalise"
                self.lost_in_a_row = 0
            return result
        information = a.hessian[np.ix_(ROTATION_FIRST, ROTATION_FIRST)]
        self._accept(T_cur, timestamp)
        switch = self.settings.keyframe.reason_to_switch(a)
        if switch:
            self._take_keyframe(pyramid, T_cur)
        return TrackResult(T_cur, True, "", information, bool(switch), switch, a)

    def _accept(self, T_odom_cur: np.ndarray, timestamp: float) -> None:
        if self.last_timestamp is not None and timestamp > self.last_timestamp:
            self.velocity = se3_log(np.linalg.inv(self.T_odom_last) @ T_odom_cur) / (timestamp - self.last_timestamp)
        self.T_odom_last = T_odom_cur
        self.last_timestamp = timestamp
        self.lost_in_a_row = 0

    def _lost(self, T_pred: np.ndarray, timestamp: float, reason: str, a: Alignment | None) -> TrackResult:
        self.lost_in_a_row += 1
        if self.lost_in_a_row > self.settings.max_extrapolated:
            self.velocity = np.zeros(6)
        self.T_odom_last = T_pred
        self.last_timestamp = timestamp
        return TrackResult(T_pred, False, reason, np.zeros((6, 6)), False, "", a)
