"""A small ray-caster for the odometry tests: a textured room (floor, ceiling, three walls) with a
textured box standing in it, rendered as intensity + depth from any camera pose.

Every face carries a smooth, band-limited texture (sums of sinusoids of its 2D face coordinates),
so bilinear interpolation is accurate; images are supersampled 2×2 (intensity averaged, depth of
the pixel centre's ray). World frame: x right, y down, z forward, like the first camera (OpenCV).
"""

from __future__ import annotations

import numpy as np

from navaid import Frame, Intrinsics

#: a Kinect-like camera at full and half resolution, and the SR4000's 176×144 ToF camera (43.6° × 34.6° FOV)
VGA = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
QVGA = VGA.scaled(0.5)
TOF = Intrinsics(176, 144, 220.0, 220.0, 87.5, 71.5)

#: axis-aligned faces: (axis, offset m, normal sign as seen from inside, texture seed)
ROOM = [(1, 1.2, -1.0, 1), (1, -1.4, 1.0, 2), (2, 3.5, -1.0, 3), (0, -2.0, 1.0, 4), (0, 2.2, -1.0, 5)]
#: box [x0, x1] × [y0, y1] × [z0, z1] (m) in front of the camera
BOX = np.array([[-0.7, 0.1], [0.3, 1.2], [1.8, 2.4]])


def _texture(a: np.ndarray, b: np.ndarray, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    value = np.full(a.shape, 0.5)
    for _ in range(6):
        f = rng.uniform(2.0, 9.0, 2) * rng.choice([-1, 1], 2)
        value += rng.uniform(0.04, 0.09) * np.sin(f[0] * a + f[1] * b + rng.uniform(0, 2 * np.pi))
    return np.clip(value, 0.0, 1.0)


def _cast(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance along each ray, intensity) of the nearest surface for N×3 world directions."""
    n = dirs.shape[0]
    best = np.full(n, np.inf)
    shade = np.zeros(n)

    def consider(axis, offset, seed, bounds):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (offset - origin[axis]) / dirs[:, axis]
        p = origin + t[:, None] * dirs
        hit = (t > 1e-6) & (t < best)
        for ax, (lo, hi) in bounds.items():
            hit &= (p[:, ax] >= lo) & (p[:, ax] <= hi)
        others = [k for k in range(3) if k != axis]
        best[hit] = t[hit]
        shade[hit] = _texture(p[hit, others[0]], p[hit, others[1]], seed)

    for axis, offset, _, seed in ROOM:
        consider(axis, offset, seed, {})
    for axis in range(3):
        for side in range(2):
            bounds = {k: BOX[k] for k in range(3) if k != axis}
            consider(axis, BOX[axis, side], 10 + 2 * axis + side, bounds)
    return best, shade


def render(T_world_camera: np.ndarray, intrinsics: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(intensity H×W float32 in [0, 1], depth H×W float32 m along z) seen from T_world_camera."""
    h, w = intrinsics.height, intrinsics.width
    R, c = T_world_camera[:3, :3], T_world_camera[:3, 3]
    gray = np.zeros((h, w))
    for dy in (-0.25, 0.25):
        for dx in (-0.25, 0.25):
            u, v = np.meshgrid(np.arange(w) + dx, np.arange(h) + dy)
            rays = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)], -1).reshape(-1, 3)
            _, shade = _cast(c, rays @ R.T)
            gray += 0.25 * shade.reshape(h, w)
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    rays = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)], -1).reshape(-1, 3)
    t, _ = _cast(c, rays @ R.T)
    depth = t.reshape(h, w)  # rays have z = 1 in the camera, so t is the depth along z
    return gray.astype(np.float32), np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)


def rendered_frame(index: int, T_world_camera: np.ndarray, intrinsics: Intrinsics, timestamp: float | None = None, as_amplitude: bool = False) -> Frame:
    """A navaid Frame of the scene: colour (grey RGB) or, with ``as_amplitude``, a ToF-like amplitude."""
    gray, depth = render(T_world_camera, intrinsics)
    frame = Frame(index=index, timestamp=index / 30.0 if timestamp is None else timestamp, intrinsics=intrinsics, depth=depth, ground_truth_pose=T_world_camera)
    if as_amplitude:
        frame.amplitude = gray * 1000.0
    else:
        frame.color = np.repeat(np.round(gray * 255.0).astype(np.uint8)[..., None], 3, axis=2)
    return frame


def angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error m, rotation error deg) between two poses."""
    E = np.linalg.inv(T_est) @ T_true
    return float(np.linalg.norm(E[:3, 3])), angle_deg(E[:3, :3])
