"""The up direction, the level frame and the ground plane the features are measured in.

The Basic Features need the Z axis (up) and heights above the ground. Sources, in order:

1. ``world_from_camera`` (T_abs_camera, z up) when an upstream plugin provides it;
2. the accelerometer: the mean specific force of the frame's IMU samples (camera frame; at rest
   it points up, −gravity);
3. the dominant large plane: the largest patch whose normal is within 45° of the camera's −y
   (the camera is held upright, pitched 0–40° down), else camera −y itself.

The *level frame* L has its origin at the camera, z up, x the camera's optical axis projected on
the horizontal, y = z × x (left): bearings are atan2(y, x) (positive to the left).
Heights are above the ground plane: ``floor`` when provided, else one of the near-horizontal
patches at least ``min_drop_m`` below the camera: the nearest of those at least
``LANDING_AREA_M2`` large (horizontally, from the camera's foot: where the user stands) when the horizontal levels below it
(each patch's median point depth) begin with two steps down of at most ``STEP_M``, or a patch
sloped like a flight descends from it (treads of a stairway going down: the user stands at its
top; the farther treads often blur into one slanted patch at 176×144); else the lowest of those
at least ``min_area_m2`` large and
at least ``MIN_AREA_SHARE`` as large as the largest (a small patch far below is a multipath
artefact of a glossy floor) that no large patch that is not horizontal reaches more than
``FOOT_BELOW_M`` below (the ground is the lowest surface: a table top seen by a head camera above
a hidden floor is not the ground when the wall behind it goes on down); else the largest smaller
one (at least ``LANDING_AREA_M2``) as deep as those patches go (``FOOT_NOISE_M``): the floor at
their foot, a strip of it beside a table a head camera looks down on. Without such a patch the
camera is at least as high as the deepest point of those non-horizontal patches (usually the
foot of a wall) when that exceeds ``default_height_m`` (a *bounded* ground), else it is assumed
``default_height_m`` above the ground (a choice: the paper measures Z in its registered map). With
a patch sloped like a flight in view the depths bound nothing (a stairwell goes below the floor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navaid import Floor, ImuSample

__all__ = ["LevelFrame", "up_from_imu", "up_from_planes", "level_frame", "ground_height"]

#: a patch is horizontal when its normal is within this of up (rad).
HORIZONTAL_RAD = np.radians(15.0)
#: largest and smallest height steps (m) between horizontal patches that chain into a stairway going down.
STEP_M = 0.3
MIN_STEP_M = 0.05
#: the ground is at least this share of the largest ground candidate's area.
MIN_AREA_SHARE = 0.3
#: the ground is not above the deepest point of a large patch that is not horizontal (a wall, a
#: box face, a far floor whose noisy grazing view fits a tilted plane) by more than this (m): the
#: ground is the lowest surface (more than the range noise and the 0.17 m of the SR4000's
#: multipath floor artefacts; small or horizontal artefacts below the floor are not counted). Not
#: applied when a patch sloped like a flight is in view: a stairwell's flight and walls go down
#: below the floor the user stands on.
FOOT_BELOW_M = 0.3
#: a horizontal patch smaller than ``min_area_m2`` is the ground when no larger one is and it lies
#: at least as deep as the large non-horizontal patches go, less this range noise (m).
FOOT_NOISE_M = 0.05
#: the least area (m²) of the nearest horizontal patch taken for the landing the user stands on at
#: the top of a stairway going down (a cane camera pitched down at the edge sees only a strip of
#: it; the lower landing, taken for the ground instead, put the stairway above the ground).
LANDING_AREA_M2 = 0.03


@dataclass
class LevelFrame:
    """``R_level_camera`` (3×3) rotates camera-frame vectors into the level frame (z up);
    ``camera_height`` (m) is the camera's height above the ground; ``source`` says where up came
    from (``world``, ``imu``, ``plane``, ``default``)."""

    R_level_camera: np.ndarray
    camera_height: float
    source: str

    @property
    def up_camera(self) -> np.ndarray:
        """Unit up vector in the camera frame."""
        return self.R_level_camera[2]

    def heights(self, points_camera: np.ndarray) -> np.ndarray:
        """Heights (m) above the ground of camera-frame points (…, 3)."""
        return points_camera @ self.up_camera + self.camera_height


def up_from_imu(samples: list[ImuSample]) -> np.ndarray | None:
    """Unit up vector in the camera frame from the mean accelerometer reading, or None."""
    acc = [s.accel for s in samples if s.accel is not None]
    if not acc:
        return None
    a = np.mean(np.asarray(acc, float), axis=0)
    norm = np.linalg.norm(a)
    return a / norm if norm > 1e-6 else None


def up_from_planes(normals: list[np.ndarray], areas: list[float]) -> np.ndarray | None:
    """The normal of the largest patch within 45° of camera −y, oriented up, or None."""
    best, best_area = None, 0.0
    for n, a in zip(normals, areas):
        n = np.asarray(n, float)
        if abs(n[1]) >= np.cos(np.radians(45.0)) and a > best_area:
            best, best_area = (n if n[1] < 0 else -n), a
    return best


def level_frame(up_camera: np.ndarray, camera_height: float, source: str) -> LevelFrame:
    """The level frame for ``up_camera`` (unit, camera frame)."""
    z = np.asarray(up_camera, float) / np.linalg.norm(up_camera)
    fwd = np.array([0.0, 0.0, 1.0]) - z[2] * z
    if np.linalg.norm(fwd) < 1e-6:  # looking straight down or up
        fwd = np.array([0.0, -1.0, 0.0]) - z[1] * z
    x = fwd / np.linalg.norm(fwd)
    y = np.cross(z, x)
    return LevelFrame(np.stack([x, y, z]), float(camera_height), source)


#: the deepest point of a patch is its ``FOOT_RANK``-th deepest (a few stray pixels set aside).
FOOT_RANK = 5


def _deepest(points: np.ndarray, up: np.ndarray) -> float:
    """Depth below the camera (m) of a patch's ``FOOT_RANK``-th deepest point (camera frame
    ``points``). Not a percentile: where a table hides the foot of the wall behind it, the wall
    reaches the floor only in a narrow strip beside the table, and its 99th percentile of depth
    was 0.1–0.2 m short of the floor (head cameras over tables)."""
    depth = -(points @ up)
    k = min(FOOT_RANK, depth.size)
    return float(np.partition(depth, depth.size - k)[depth.size - k])


def _steps_down(top: float, levels: list[float]) -> bool:
    """Whether the horizontal levels (depths below the camera, m) below ``top`` begin with two
    steps down of ``MIN_STEP_M``–``STEP_M`` each (the first treads of a stairway going down;
    farther treads often blur into one slanted patch, so only the first two are required)."""
    below = np.sort([h for h in levels if h > top + MIN_STEP_M])
    return below.size >= 2 and below[0] - top <= STEP_M and MIN_STEP_M <= below[1] - below[0] <= STEP_M


#: slope (rad) of a patch in which the treads of a flight blur together (stairs rise 23–39°), and
#: the least area (m²) and height span (m) of such a patch.
FLIGHT_SLOPE_RAD = (np.radians(20.0), np.radians(42.0))
FLIGHT_AREA_M2 = 0.3
FLIGHT_DROP_M = 0.3


def _flight_like(plane: np.ndarray, up: np.ndarray, area: float) -> bool:
    """Whether a patch is sloped like a flight of stairs (``FLIGHT_SLOPE_RAD``) and at least
    ``FLIGHT_AREA_M2`` large."""
    slope = np.arccos(min(abs(float(np.asarray(plane[:3]) @ up)), 1.0))
    return bool(FLIGHT_SLOPE_RAD[0] <= slope <= FLIGHT_SLOPE_RAD[1]) and area >= FLIGHT_AREA_M2


def _flight_down(top: float, up: np.ndarray, flights: list[np.ndarray]) -> bool:
    """Whether one of the ``flights`` (the points of the patches sloped like a flight of stairs,
    :func:`_flight_like`) starts within ``STEP_M`` below the level ``top`` (depth below the
    camera, m) and descends at least ``FLIGHT_DROP_M`` below it (far treads blurred into a
    slope)."""
    for pts in flights:
        depth = -(pts[:: max(1, len(pts) // 500)] @ up)
        if depth.min() <= top + STEP_M and depth.max() >= top + FLIGHT_DROP_M:
            return True
    return False


def ground_height(
    up_camera: np.ndarray,
    planes: list[np.ndarray],
    areas: list[float],
    points: list[np.ndarray],
    floor: Floor | None,
    min_drop_m: float = 0.3,
    min_area_m2: float = 0.1,
    default_height_m: float = 0.8,
) -> tuple[float, int | None, str]:
    """(camera height above the ground (m), index of the ground patch or None, where the height
    comes from: ``"floor"``, ``"patch"`` (the ground patch), ``"feet"`` (the deepest point of the
    large patches that are not horizontal, when it is more than ``default_height_m`` below the
    camera: a lower bound, usually the foot of a wall — the ground is at least that low) or
    ``"assumed"`` (``default_height_m``)).

    ``planes`` [n, d], ``points`` (M, 3) of each patch, camera frame; with ``floor`` the camera
    height is the floor plane's d (n·X + d = 0, n up, so the camera at X = 0 is d above it)."""
    up = np.asarray(up_camera, float)
    candidates = []  # (reach, depth below the camera, index)
    levels = []  # depths below the camera of every horizontal patch
    foot = 0.0  # deepest point (depth below the camera, m) of a large patch that is not horizontal
    flights = []  # the points of the patches sloped like a flight of stairs
    for i, (pl, a, pts) in enumerate(zip(planes, areas, points)):
        n = np.asarray(pl[:3], float)
        c = float(n @ up)
        sub = pts[:: max(1, len(pts) // 1000)]  # a regular subsample is enough for percentiles
        depth = -(sub @ up)
        if abs(c) < np.cos(HORIZONTAL_RAD):
            if a >= min_area_m2:
                foot = max(foot, _deepest(pts, up))
            if _flight_like(pl, up, a):  # a horizontal patch never is
                flights.append(pts)
            continue
        # the camera's height above it where its points are: its plane extrapolated to the
        # camera's foot is not (a far floor seen at a grazing angle fits a plane tilted 2–3° by
        # the range noise, 0.1–0.2 m off below the camera; the floor is level, up is known)
        h = float(np.median(depth))
        levels.append(h)
        if h < min_drop_m or a < LANDING_AREA_M2:
            continue
        horizontal = sub + np.outer(depth, up)
        candidates.append((float(np.percentile(np.linalg.norm(horizontal, axis=1), 2)), float(h), i))
    if flights:
        foot = 0.0  # a stairwell's flight and walls go down below the floor the user stands on
    best = None
    if candidates:
        large = [c for c in candidates if areas[c[2]] >= min_area_m2]
        tops = list(dict.fromkeys(c for c in (min(candidates), min(large, default=None)) if c is not None))
        best = next((c for c in tops if _steps_down(c[1], levels) or _flight_down(c[1], up, flights)), None)
        if best is None:
            standing = [c for c in large if foot <= c[1] + FOOT_BELOW_M]
            if standing:
                largest = max(areas[c[2]] for c in standing)
                best = max((c for c in standing if areas[c[2]] >= MIN_AREA_SHARE * largest), key=lambda c: c[1])
            elif foot > 0.0:
                # no large patch is the ground: a smaller one as deep as the walls go is the floor
                # at their foot (a head camera over a table sees only a strip of floor beside it)
                at_foot = [c for c in candidates if c[1] >= foot - FOOT_NOISE_M]
                best = max(at_foot, key=lambda c: areas[c[2]], default=None)
    if floor is not None:
        return float(floor.plane_camera[3]), None if best is None else best[2], "floor"
    if best is None:
        return (foot, None, "feet") if foot > default_height_m else (default_height_m, None, "assumed")
    return best[1], best[2], "patch"
