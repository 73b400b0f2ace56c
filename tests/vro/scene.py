"""A small analytic ray caster for the VRO-FICP tests: a room with a box, rendered as a ToF-like
point image (camera frame OpenCV, metres). Axis-aligned boxes in the world frame (z up)."""

from __future__ import annotations

import numpy as np

#: (min corner, max corner) of the room's interior and of a box standing in it (m).
ROOM = (np.array([-1.0, -2.0, 0.0]), np.array([5.0, 2.0, 2.5]))
BOX = (np.array([2.0, -0.6, 0.0]), np.array([2.8, 0.4, 0.9]))

#: camera axes (x right, y down, z forward) expressed in a z-up world looking along +x
R_WORLD_CAMERA_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def camera_pose(x: float, y: float, z: float, yaw: float, pitch: float) -> np.ndarray:
    """T_world_camera at (x, y, z) m, yaw (rad, left positive) and pitch (rad, down positive)."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ R_WORLD_CAMERA_LEVEL
    T[:3, 3] = (x, y, z)
    return T


def render_points(T_world_camera: np.ndarray, width: int = 176, height: int = 144, f: float = 220.0) -> np.ndarray:
    """H×W×3 float32 camera-frame points of the room-and-box scene seen from T_world_camera."""
    u, v = np.meshgrid(np.arange(width) - (width - 1) / 2, np.arange(height) - (height - 1) / 2)
    rays_c = np.stack([u / f, v / f, np.ones_like(u)], axis=-1).reshape(-1, 3)
    R, o = T_world_camera[:3, :3], T_world_camera[:3, 3]
    d = rays_c @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        # inside the room: the nearest exit through its walls, floor or ceiling
        t_room = np.where(d > 0, (ROOM[1] - o) / d, (ROOM[0] - o) / d)
        t = np.nanmin(np.where(t_room > 0, t_room, np.inf), axis=1)
        # the box: slab intersection from outside
        t1, t2 = (BOX[0] - o) / d, (BOX[1] - o) / d
        t_near = np.nanmax(np.minimum(t1, t2), axis=1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    hit_box = (t_near <= t_far) & (t_near > 0)
    t = np.where(hit_box & (t_near < t), t_near, t)
    return (rays_c * t[:, None]).reshape(height, width, 3).astype(np.float32)
