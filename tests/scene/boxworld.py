"""A small ray-cast world of axis-aligned boxes for the scene tests (no sim needed).

World frame = absolute frame: z up, floor z = 0. The camera (OpenCV axes) sits at ``position``
looking along ``yaw`` (rad about z, 0 = +x) pitched down by ``pitch`` (rad) and rolled by ``roll``.
Every box face gets a flat shade from its box and its normal, the floor a checkerboard with 0.5 m
Manhattan-aligned tiles, so LSD finds lines along the three Manhattan directions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navaid import Frame, Intrinsics

K640 = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def camera_rotation(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """R_world_camera for a camera looking along ``yaw``, pitched down ``pitch``, rolled ``roll``."""
    # camera axes in the world when yaw = pitch = roll = 0: x_c = −y_w (right), y_c = −z_w, z_c = x_w
    base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    cz, sz = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    cp, sp = np.cos(pitch), np.sin(pitch)
    Ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])  # about the world y: +pitch looks down
    cr, sr = np.cos(roll), np.sin(roll)
    Rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx @ base


@dataclass
class BoxWorld:
    """Axis-aligned ``boxes`` (lo, hi) corners in the world; ``walls`` is the room's inner
    rectangle (lo, hi) in x, y with walls of 0.1 m and a ceiling at ``ceiling`` m."""

    room_lo: tuple[float, float] = (-1.0, -3.0)
    room_hi: tuple[float, float] = (7.0, 3.0)
    ceiling: float = 2.6
    obstacles: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = field(default_factory=list)

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        (x0, y0), (x1, y1), t = self.room_lo, self.room_hi, 0.1
        h = self.ceiling
        walls = [
            ((x0 - t, y0 - t, 0.0), (x0, y1 + t, h)),
            ((x1, y0 - t, 0.0), (x1 + t, y1 + t, h)),
            ((x0, y0 - t, 0.0), (x1, y0, h)),
            ((x0, y1, 0.0), (x1, y1 + t, h)),
        ]
        return [(np.array(lo, float), np.array(hi, float)) for lo, hi in walls + list(self.obstacles)]

    def footprints(self) -> list[np.ndarray]:
        """(4, 2) floor footprints of the obstacles (not the walls)."""
        return [np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]]) for lo, hi in self.obstacles]

    def render(self, position, R_wc: np.ndarray, K: Intrinsics = K640, index: int = 0, noise: float = 0.0,
               rng: np.random.Generator | None = None) -> Frame:
        """A frame (colour, depth in m) seen from ``position`` with rotation R_world_camera."""
        v, u = np.mgrid[0 : K.height, 0 : K.width].astype(np.float64)
        rays_c = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)
        d = rays_c @ R_wc.T  # world directions, camera-z component 1
        o = np.asarray(position, float)
        best = np.full(len(d), np.inf)
        shade = np.zeros(len(d))
        with np.errstate(divide="ignore", invalid="ignore"):
            # floor z = 0 and ceiling
            for zp, base in ((0.0, None), (self.ceiling, 230.0)):
                t = (zp - o[2]) / d[:, 2]
                ok = (t > 0) & (t < best)
                if base is None:
                    p = o + t[:, None] * d
                    tile = (np.floor(p[:, 0] / 0.5) + np.floor(p[:, 1] / 0.5)) % 2
                    val = np.where(tile > 0, 90.0, 170.0)
                else:
                    val = np.full(len(d), base)
                best = np.where(ok, t, best)
                shade = np.where(ok, val, shade)
            for k, (lo, hi) in enumerate(self.boxes()):
                t1, t2 = (lo - o) / d, (hi - o) / d
                tmin = np.nanmax(np.minimum(t1, t2), axis=1)
                tmax = np.nanmin(np.maximum(t1, t2), axis=1)
                axis = np.nanargmax(np.minimum(t1, t2), axis=1)
                ok = (tmax >= tmin) & (tmin > 0) & (tmin < best)
                val = 60.0 + (37.0 * k) % 120 + 30.0 * axis
                best = np.where(ok, tmin, best)
                shade = np.where(ok, val, shade)
        depth = np.where(np.isfinite(best), best, 0.0).reshape(K.height, K.width)  # t along d: d has camera z = 1
        if noise > 0:
            rng = rng or np.random.default_rng(0)
            depth = depth + rng.normal(0, 1, depth.shape) * noise * depth**2
        depth = np.where((depth > 0.3) & (depth < 8.0), depth, 0.0).astype(np.float32)
        gray = np.clip(shade.reshape(K.height, K.width), 0, 255).astype(np.uint8)
        color = np.repeat(gray[..., None], 3, axis=2)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R_wc, o
        return Frame(index=index, timestamp=index / 30.0, intrinsics=K, color=color, depth=depth, ground_truth_pose=T)


def floor_plane_camera(T_world_camera: np.ndarray) -> np.ndarray:
    """The world floor z = 0 as [a, b, c, d] in the camera frame (normal up)."""
    plane_w = np.array([0.0, 0.0, 1.0, 0.0])
    return T_world_camera.T @ plane_w
