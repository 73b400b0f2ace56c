"""The scene plugin ``gmm-recognizer``: plane segmentation and GMM object recognition on each
frame (Ye et al. 2016 §V), as objects and waypoints for the guidance plugin.

``needs`` depth; ``uses`` the ToF ``points`` (else depth is back-projected), ``confidence`` and
``amplitude`` (dark surfaces), ``imu`` (up from the accelerometer), ``floor`` (heights above it)
and ``world_from_camera`` (up, and the waypoints in the absolute frame); without them it finds the
up direction and the ground itself (:mod:`.up`). It works on the current frame, or with
``frames: N`` on the last N frames registered with ``world_from_camera`` (else the odometry
``pose``) and rendered into one widened virtual view (:mod:`.registration`).

Provides ``objects`` (SceneObject per recognised object: class, confidence, centre in the camera
frame, extent (width, depth, height) m, horizontal distance m and bearing rad, positive left of the
camera's facing) and ``waypoints`` (a doorway's centre on the floor, a stairway's first step;
``position_abs`` in the absolute frame with ``world_from_camera``, else in the level frame of the
camera: origin at the camera, x its facing on the horizontal, y left).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from navaid import PluginConfig, PluginError, Scene, SceneObject, Waypoint

from .clustering import RecognisedObject
from .model import SHIPPED_MODEL, load_model
from .recognizer import recognise
from .registration import FrameWindow

__all__ = ["GmmRecognizer", "GmmRecognizerConfig"]

WAYPOINT_LABEL = {"doorway": "doorway centre", "stairway": "first stair"}


class GmmRecognizerConfig(PluginConfig):
    model: str | None = Field(None, description="trained model file (JSON from `navaid gmm train`); default: the model shipped with the plugin")
    max_width: int = Field(176, ge=32, le=640, description="width of the organised grid (px, 32–640): a wider frame is subsampled by a whole step (640 → 160)")
    camera_height_m: float = Field(0.8, gt=0.1, le=2.5, description="camera height above the ground assumed when neither `floor` nor a ground plane is seen (m, 0.1–2.5)")
    min_confidence: float = Field(0.0, ge=0.0, le=1.0, description="report objects with at least this confidence (0–1)")
    frames: int = Field(1, ge=1, le=10, description="recognise on the last N frames registered with the estimated poses (`world_from_camera`, else `pose`; 1 = the current frame only; 1–10)")
    frames_margin_px: int = Field(24, ge=0, le=96, description="with frames > 1: grid pixels the registered view extends beyond the current field of view on each side (px, 0–96)")


class GmmRecognizer(Scene):
    """NCC-RANSAC planes, BF/LLF/HLF features, the 8-GMM plane classifier and recursive plane
    clustering (CRC paper §V); provides ``objects`` and ``waypoints`` (see the module docstring)."""

    name = "gmm-recognizer"
    Config = GmmRecognizerConfig
    needs = ("depth",)
    uses = ("points", "confidence", "amplitude", "imu", "floor", "world_from_camera", "pose")
    provides = ("objects", "waypoints")

    def open(self) -> None:
        path = self.config.model or SHIPPED_MODEL
        try:
            self.classifier = load_model(path)
        except ValueError as exc:
            raise PluginError(str(exc)) from None
        self.counts: dict[str, int] = {}
        c = self.config
        self.window = FrameWindow(c.frames, c.max_width, c.frames_margin_px) if c.frames > 1 else None

    def process(self, state):
        T = state.world_from_camera
        frame, width = state.frame, self.config.max_width
        if self.window is not None:
            frame = self.window.register(frame, T if T is not None else state.pose)
            width = max(width, frame.intrinsics.width)
        a = recognise(
            frame, self.classifier, floor=state.floor, world_from_camera=T,
            max_width=width, default_height_m=self.config.camera_height_m,
        )
        R = a.level.R_level_camera
        h = a.level.camera_height
        objects, waypoints = [], []
        for obj in a.objects:
            if obj.confidence < self.config.min_confidence:
                continue
            objects.append(SceneObject(obj.cls, float(obj.confidence), _to_camera(obj.position, R, h), obj.extent.copy(), obj.distance, obj.bearing))
            self.counts[obj.cls] = self.counts.get(obj.cls, 0) + 1
            if obj.cls in WAYPOINT_LABEL:
                waypoints.append(Waypoint(obj.cls, _abs_xy(obj, R, h, T), WAYPOINT_LABEL[obj.cls]))
        return {"objects": objects, "waypoints": waypoints}

    def finish(self) -> dict:
        return {"objects_per_class": dict(sorted(self.counts.items()))}


def _to_camera(p_level: np.ndarray, R: np.ndarray, height: float) -> np.ndarray:
    """Level-frame point (z = height above the ground) to the camera frame."""
    return R.T @ (np.asarray(p_level, float) - np.array([0.0, 0.0, height]))


def _abs_xy(obj: RecognisedObject, R: np.ndarray, height: float, T: np.ndarray | None) -> np.ndarray:
    if T is None:
        return np.asarray(obj.anchor[:2], float).copy()
    p = _to_camera(obj.anchor, R, height)
    return (np.asarray(T, float) @ np.append(p, 1.0))[:2]
