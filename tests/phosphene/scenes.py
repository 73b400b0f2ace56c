"""Known-geometry scenes for the phosphene tests and benchmark: a head-mounted camera 1.6 m above
the floor of a corridor, with the states the scene plugins would provide built from the geometry.

Absolute frame: z up, x along the corridor, y left; floor z = 0; walls at y = ±WALL_Y; a box
obstacle standing on the floor. The free-space polygon is the corridor ahead minus the box's
shadow (non-convex), as §3.3 builds it.
"""

from __future__ import annotations

import numpy as np

from navaid import Floor, Frame, FreeSpace, Guidance, Intrinsics, Obstacle, State

INTRINSICS = Intrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5)
CAMERA_HEIGHT = 1.6
WALL_Y = 1.2
BOX = np.array([[3.0, 0.2], [3.6, 0.2], [3.6, 0.9], [3.0, 0.9]])  # footprint (x, y), m
BOX_HEIGHT = 0.8


def camera_pose(x: float = 0.0, y: float = 0.0, pitch_deg: float = 25.0, yaw_deg: float = 0.0) -> np.ndarray:
    """T_abs_camera of an OpenCV camera at (x, y, 1.6 m) looking along yaw, pitched down."""
    p, yw = np.radians(pitch_deg), np.radians(yaw_deg)
    forward = np.array([np.cos(p) * np.cos(yw), np.cos(p) * np.sin(yw), -np.sin(p)])
    right = np.array([np.sin(yw), -np.cos(yw), 0.0])
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([right, down, forward])
    T[:3, 3] = [x, y, CAMERA_HEIGHT]
    return T


def corridor_polygon(x0: float) -> np.ndarray:
    """Free space seen from a camera at (x0, 0) (x0 ≤ 2 m), counter-clockwise: the corridor
    between the walls within the ±31° field of view and 8 m ahead, minus the box's shadow (the
    box's front faces and the rays past its extreme corners bound it)."""
    fov_x = x0 + WALL_Y / np.tan(np.radians(31.0))
    low = BOX[1]  # (3.6, 0.2): the corner with the smallest bearing
    high = BOX[3]  # (3.0, 0.9): the corner with the largest bearing
    far = x0 + 8.0
    low_far = low[1] * (far - x0) / (low[0] - x0)
    high_wall = x0 + (high[0] - x0) * WALL_Y / high[1]
    return np.array(
        [
            [x0, 0.0],
            [fov_x, -WALL_Y],
            [far, -WALL_Y],
            [far, low_far],
            [low[0], low[1]],
            [BOX[0, 0], BOX[0, 1]],
            [high[0], high[1]],
            [high_wall, WALL_Y],
            [fov_x, WALL_Y],
        ]
    )


def render_depth(T_abs_camera: np.ndarray, K: Intrinsics = INTRINSICS) -> np.ndarray:
    """H×W float32 depth (m along the optical axis) of the corridor: floor, two walls, the box."""
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], -1)
    R, C = T_abs_camera[:3, :3], T_abs_camera[:3, 3]
    d = rays @ R.T  # directions in the absolute frame, camera z component 1
    best = np.full(u.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -C[2] / d[..., 2]
        best = np.where(t > 0, np.minimum(best, t), best)
        for wall in (WALL_Y, -WALL_Y):
            t = (wall - C[1]) / d[..., 1]
            best = np.where(t > 0, np.minimum(best, t), best)
        lo, hi = np.array([BOX[0, 0], BOX[0, 1], 0.0]), np.array([BOX[2, 0], BOX[2, 1], BOX_HEIGHT])
        t1, t2 = (lo - C) / d, (hi - C) / d
        t_in = np.max(np.minimum(t1, t2), axis=-1)
        t_out = np.min(np.maximum(t1, t2), axis=-1)
        box = (t_in <= t_out) & (t_in > 0)
        best = np.where(box, np.minimum(best, t_in), best)
    best[~np.isfinite(best) | (best > 10.0)] = 0.0
    return best.astype(np.float32)


def corridor_state(x: float = 0.0, pitch_deg: float = 25.0, index: int = 0, heading: float | None = None, images: bool = True) -> State:
    """The state the pipeline would hold for a camera at (x, 0, 1.6) in the corridor."""
    T = camera_pose(x, 0.0, pitch_deg)
    depth = render_depth(T) if images else None
    color = None
    if images:
        shade = np.clip(255 - depth * 40, 0, 255).astype(np.uint8)
        color = np.repeat(shade[:, :, None], 3, axis=2)
    frame = Frame(index=index, timestamp=index / 30.0, intrinsics=INTRINSICS, color=color, depth=depth, ground_truth_pose=T)
    state = State(frame)
    plane_abs = np.array([0.0, 0.0, 1.0, 0.0])
    plane_cam = T.T @ plane_abs
    state.world_from_camera = T
    state.floor = Floor(plane_camera=plane_cam, inlier_ratio=0.5, plane_abs=plane_abs)
    poly = corridor_polygon(x)
    poly3 = np.column_stack([poly, np.zeros(len(poly)), np.ones(len(poly))]) @ np.linalg.inv(T).T
    state.free_space = FreeSpace(polygon_abs=poly, polygon_camera=poly3[:, :3])
    centre = np.array([BOX[:, 0].mean(), BOX[:, 1].mean(), BOX_HEIGHT / 2, 1.0])
    centre_cam = (np.linalg.inv(T) @ centre)[:3]
    rel = BOX.mean(axis=0) - T[:2, 3]
    state.obstacles = [
        Obstacle(centroid_camera=centre_cam, footprint_abs=BOX.copy(), height=BOX_HEIGHT, distance=float(np.hypot(*rel)), bearing=float(np.arctan2(rel[1], rel[0])))
    ]
    if heading is not None:
        state.guidance = Guidance(heading=heading, source="manhattan")
    return state
