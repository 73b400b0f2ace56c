"""The typed state that flows through a pipeline.

A sensor produces a :class:`Frame`; the core wraps it in a :class:`State` and hands it to the
estimators, then the scene plugins, then (fanned out) the outputs. Each plugin returns the fields
it ``provides``; the core stores them on the state.

Conventions (see ``DESIGN.md``):

* Camera frame: OpenCV (x right, y down, z forward), metres.
* Absolute frame (helmet paper §3.2): aligned with the Manhattan directions, z up, x the Manhattan
  direction nearest the user's front at the first frame, y left.
* Poses are ``T_a_b`` 4×4 float64 arrays mapping ``b`` coordinates into ``a``.
* Angles in radians inside code; degrees only at the user-facing edge.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Intrinsics",
    "ImuSample",
    "Frame",
    "Tracking",
    "Floor",
    "FreeSpace",
    "Obstacle",
    "SceneObject",
    "Waypoint",
    "WallPlane",
    "Guidance",
    "CaneStatus",
    "State",
    "FRAME_FIELDS",
    "STATE_FIELDS",
    "ALL_FIELDS",
    "STATE_FIELD_TYPES",
]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the depth-registered colour camera.

    ``fx, fy, cx, cy`` in pixels; ``width, height`` in pixels; ``distortion`` are OpenCV's
    (k1, k2, p1, p2, k3) coefficients, empty when the images are rectified.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = ()

    @property
    def matrix(self) -> np.ndarray:
        """The 3×3 camera matrix K (float64)."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]], dtype=np.float64
        )

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics of the image resized by ``factor`` (0.5 = half resolution).

        Uses the pixel-centre convention: a pixel centre u maps to (u + 0.5)·factor − 0.5.
        """
        return Intrinsics(
            width=int(round(self.width * factor)),
            height=int(round(self.height * factor)),
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
            distortion=self.distortion,
        )

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ImuSample:
    """One inertial sample in the camera frame.

    ``timestamp`` in seconds (same clock as :attr:`Frame.timestamp`); ``gyro`` angular rate in
    rad/s; ``accel`` specific force in m/s² (at rest it points up, i.e. −gravity). Either may be
    None when the device only has the other.
    """

    timestamp: float
    gyro: tuple[float, float, float] | None = None
    accel: tuple[float, float, float] | None = None


@dataclass
class Frame:
    """One synchronised capture from a sensor.

    Attributes:
        index: 0-based frame number within the run, assigned by the sensor.
        timestamp: capture time in seconds (device or recording clock).
        receive_time: host wall-clock time (s, Unix) at which the frame was received.
        intrinsics: camera intrinsics of ``color``/``depth``.
        color: H×W×3 uint8 RGB image, or None.
        depth: H×W float32 depth along the optical axis in metres, 0 = invalid, or None.
        amplitude: H×W float32 ToF amplitude (arbitrary units, larger = brighter), or None.
        confidence: H×W float32 ToF confidence in [0, 1], or None.
        points: H×W×3 float32 camera-frame XYZ in metres (ToF cameras measure these), or None.
        imu: inertial samples between the previous frame and this one.
        ground_truth_pose: T_world_camera (4×4) from motion capture or the simulator, or None.
        truth: simulator ground truth for scene fields (``floor_plane_camera``,
            ``free_space_abs``, ``obstacles``, ``labels``, ...), or None for real sensors.
    """

    index: int
    timestamp: float
    intrinsics: Intrinsics
    receive_time: float = 0.0
    color: np.ndarray | None = None
    depth: np.ndarray | None = None
    amplitude: np.ndarray | None = None
    confidence: np.ndarray | None = None
    points: np.ndarray | None = None
    imu: list[ImuSample] = field(default_factory=list)
    ground_truth_pose: np.ndarray | None = None
    truth: dict[str, Any] | None = None

    @property
    def gray(self) -> np.ndarray | None:
        """Intensity as H×W float32 in [0, 1]: luminance of ``color``, else normalised amplitude."""
        if self.color is not None:
            c = self.color.astype(np.float32)
            return (0.299 * c[..., 0] + 0.587 * c[..., 1] + 0.114 * c[..., 2]) / 255.0
        if self.amplitude is not None:
            a = self.amplitude.astype(np.float32)
            top = float(np.percentile(a, 99.5)) if a.size else 0.0
            return np.clip(a / top, 0.0, 1.0) if top > 0 else np.zeros_like(a)
        return None


@dataclass
class Tracking:
    """Health of a pose estimator for this frame.

    ``ok`` False means the pose was not measured (tracking lost) and was extrapolated; ``reason``
    says why (``residual``, ``inliers``, ``degenerate``, ...). ``residual`` is the estimator's final
    robust cost per residual (unitless), ``inlier_ratio`` in [0, 1], ``keyframe`` True when this
    frame became the reference.
    """

    ok: bool = True
    reason: str = ""
    residual: float | None = None
    inlier_ratio: float | None = None
    keyframe: bool = False
    iterations: int | None = None


@dataclass
class Floor:
    """The floor plane n·X + d = 0 in the camera frame: unit normal pointing up, d in metres.

    ``plane_camera`` = [a, b, c, d]; ``inlier_ratio`` is the fraction of valid points on it.
    """

    plane_camera: np.ndarray
    inlier_ratio: float
    plane_abs: np.ndarray | None = None


@dataclass
class FreeSpace:
    """The walkable free-space polygon on the floor, vertices in boundary order.

    ``polygon_abs``: N×2 (x, y) in metres in the absolute frame; ``polygon_camera``: N×3 camera-frame
    points on the floor plane.
    """

    polygon_abs: np.ndarray
    polygon_camera: np.ndarray


@dataclass
class Obstacle:
    """An obstacle above the floor.

    ``centroid_camera`` (3,) m; ``footprint_abs`` M×2 m (floor-projected bounding box);
    ``height`` above the floor (m); ``distance`` horizontal distance from the user (m);
    ``bearing`` in radians, positive to the user's left (absolute frame, x forward).
    """

    centroid_camera: np.ndarray
    footprint_abs: np.ndarray
    height: float
    distance: float
    bearing: float


@dataclass
class SceneObject:
    """A recognised object (CRC recogniser classes: stairway, doorway, hallway, table, monitor,
    box/parallelepiped, wall, ground).

    ``position_camera`` (3,) m; ``extent`` (3,) m (width, depth, height); ``distance`` m;
    ``bearing`` rad positive left; ``confidence`` in [0, 1].
    """

    label: str
    confidence: float
    position_camera: np.ndarray
    extent: np.ndarray
    distance: float
    bearing: float


@dataclass
class Waypoint:
    """A place the user may be guided to: ``position_abs`` (2,) m in the absolute frame."""

    kind: str
    position_abs: np.ndarray
    label: str = ""


@dataclass
class WallPlane:
    """A detected vertical wall: n·X + d = 0 in the absolute frame (unit horizontal normal)."""

    plane_abs: np.ndarray
    extent_m: float = 0.0


@dataclass
class Guidance:
    """Which way the user should go.

    ``heading`` desired heading in the absolute frame (rad, 0 = +x, positive counter-clockwise,
    i.e. to the left); ``source`` (manhattan, free-space, waypoint, floorplan); ``confidence`` in
    [0, 1]; ``waypoint`` (2,) m absolute or None; ``remaining_m`` distance to the destination or
    None; ``instruction`` the next spoken instruction, or "".
    """

    heading: float
    source: str
    confidence: float = 1.0
    waypoint: np.ndarray | None = None
    remaining_m: float | None = None
    instruction: str = ""
    arrived: bool = False


@dataclass
class CaneStatus:
    """The Co-Robotic Cane's state: ``mode`` "active" or "passive", and why (``reason``)."""

    mode: str
    reason: str = ""
    slip_deg_s: float | None = None


#: Fields a sensor may provide (they live on the :class:`Frame`), with their documentation.
FRAME_FIELDS: dict[str, str] = {
    "color": "H×W×3 uint8 RGB image",
    "depth": "H×W float32 depth in metres, 0 = invalid",
    "amplitude": "H×W float32 ToF amplitude",
    "confidence": "H×W float32 ToF confidence in [0, 1]",
    "points": "H×W×3 float32 camera-frame XYZ in metres",
    "imu": "list of ImuSample (gyro rad/s, accel m/s²)",
    "ground_truth_pose": "T_world_camera 4×4 from motion capture or the simulator",
    "truth": "simulator ground truth for the scene fields",
}

#: Fields estimators and scene plugins may provide, with their documentation.
STATE_FIELDS: dict[str, str] = {
    "pose": "T_odom_camera 4×4 float64: camera in the odometry frame (first frame = identity)",
    "pose_information": "6×6 information matrix of the pose increment (rotation first, then translation)",
    "tracking": "Tracking: estimator health for this frame",
    "world_from_camera": "T_abs_camera 4×4: camera in the absolute (Manhattan, z-up) frame",
    "floor": "Floor: floor plane in the camera frame",
    "free_space": "FreeSpace: walkable polygon on the floor",
    "obstacles": "list of Obstacle",
    "objects": "list of SceneObject",
    "waypoints": "list of Waypoint",
    "walls": "list of WallPlane",
    "guidance": "Guidance: desired heading and instruction",
    "cane": "CaneStatus: the cane's mode (reported by the rolling-tip output)",
}

ALL_FIELDS: dict[str, str] = {**FRAME_FIELDS, **STATE_FIELDS}

#: The value type of each state field: a dataclass, a list of one (``[Obstacle]``), or ``np.ndarray``.
STATE_FIELD_TYPES: dict[str, Any] = {
    "pose": np.ndarray,
    "pose_information": np.ndarray,
    "tracking": Tracking,
    "world_from_camera": np.ndarray,
    "floor": Floor,
    "free_space": FreeSpace,
    "obstacles": [Obstacle],
    "objects": [SceneObject],
    "waypoints": [Waypoint],
    "walls": [WallPlane],
    "guidance": Guidance,
    "cane": CaneStatus,
}


class State:
    """Everything known about one frame: the :class:`Frame` plus what plugins provided.

    Known fields are attributes (None until provided). Third-party plugins may provide extra fields
    whose names contain a dot (``myplugin.score``); those live in :attr:`extra`.
    ``timings_ms`` holds each plugin's processing time in milliseconds.
    """

    __slots__ = ("frame", *STATE_FIELDS, "extra", "timings_ms", "t_received")

    def __init__(self, frame: Frame, t_received: float = 0.0):
        self.frame = frame
        for name in STATE_FIELDS:
            setattr(self, name, None)
        self.extra: dict[str, Any] = {}
        self.timings_ms: dict[str, float] = {}
        #: host monotonic time (s) at which the core got the frame; for latency.
        self.t_received = t_received

    @property
    def timestamp(self) -> float:
        return self.frame.timestamp

    def get(self, name: str) -> Any:
        """Value of a frame or state field (None when absent)."""
        if name in STATE_FIELDS:
            return getattr(self, name)
        if name in FRAME_FIELDS:
            value = getattr(self.frame, name)
            return value if not (isinstance(value, list) and not value) else None
        return self.extra.get(name)

    def set(self, name: str, value: Any) -> None:
        """Store a provided field."""
        if name in STATE_FIELDS:
            setattr(self, name, value)
        elif "." in name:
            self.extra[name] = value
        else:
            raise KeyError(f"unknown state field {name!r}; valid: {', '.join(STATE_FIELDS)}")

    def has(self, name: str) -> bool:
        return self.get(name) is not None
