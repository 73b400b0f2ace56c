"""The chess floor and the ceiling lines (helmet paper §4, §5.2, Fig. 5).

* Chess floor: the phosphene rays that land inside the free-space polygon (Plücker test, §4.1)
  are lit with a chess pattern obtained by quantising the landing point's absolute X and Y by the
  tile size, so the squares stay put in the world and slide past as the user walks; white and gray
  squares, black (off) = not walkable. With a single lit level the squares are white and off, and
  the polygon's borders (lit floor phosphenes next to unlit ones) are drawn white instead.
* Ceiling lines: two lines on a virtual ceiling, parallel to the heading, one on each side of the
  user (``corridor_width_m`` apart, ``ceiling_height_m`` above the floor), converging to the
  heading's vanishing point. They are tested in the virtual image with Plücker coordinates: a
  line L moved into the camera frame by G(T_camera_abs) projects to the image line l̄ (its
  moment); a phosphene is lit when its distance to that image line is under half a phosphene
  spacing and it sees the half-line ahead of the user (not the part behind).
"""

from __future__ import annotations

import numpy as np

from .config import PhospheneConfig
from .plucker import cross, lines_through_points, transform_lines
from .scene_view import SceneView

__all__ = ["chess_floor", "ceiling_lines", "floor_border"]


def chess_floor(view: SceneView, cfg: PhospheneConfig, neighbours: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(intensities (N,) in [0, 1], floor (N,) bool) of the chess floor; all off without a
    pose, floor or polygon."""
    n = len(view.camera)
    hits = view.floor_hits
    if hits is None:
        return np.zeros(n), np.zeros(n, bool)
    hit, xy = hits
    values = np.zeros(n)
    ij = np.floor(xy[hit] / cfg.tile_m).astype(np.int64)
    white = (ij[:, 0] + ij[:, 1]) % 2 == 0
    if cfg.levels == 2:
        values[hit] = np.where(white, 1.0, 0.0)
        values[floor_border(hit, neighbours)] = 1.0
    else:
        values[hit] = np.where(white, 1.0, cfg.gray_level)
    return values, hit


def floor_border(floor: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """(N,) bool: floor phosphenes with at least one non-floor neighbour (``neighbours`` (N, K)
    indices from :meth:`PhospheneMap.neighbours`)."""
    return floor & ~np.all(floor[neighbours], axis=1)


def ceiling_lines(view: SceneView, cfg: PhospheneConfig) -> np.ndarray:
    """(N,) bool: phosphenes on the two ceiling lines towards the heading's vanishing point
    (none without a pose and a floor)."""
    n = len(view.camera)
    T = view.T_abs_camera
    if T is None or view.camera_height_m is None:
        return np.zeros(n, bool)
    h = view.heading_abs
    along = np.array([np.cos(h), np.sin(h), 0.0])
    left = np.array([-np.sin(h), np.cos(h), 0.0])
    above = cfg.ceiling_height_m - view.camera_height_m  # ceiling above the camera (m)
    centre = view.camera_centre_abs
    starts = np.array([centre + s * 0.5 * cfg.corridor_width_m * left + [0.0, 0.0, above] for s in (1.0, -1.0)])
    lines_abs = lines_through_points(starts, starts + along)
    T_camera_abs = np.linalg.inv(T)
    lines_cam = transform_lines(T_camera_abs, lines_abs)
    m = view.camera.rays_camera  # (N, 3), z = 1
    start_cam = starts @ T_camera_abs[:3, :3].T + T_camera_abs[:3, 3]
    on_line = np.zeros(n, bool)
    for (l, l_bar), p0 in zip(((L[:3], L[3:]) for L in lines_cam), start_cam):
        norm_xy = np.hypot(l_bar[0], l_bar[1])
        if norm_xy < 1e-12:
            continue  # the line passes through the camera centre: it projects to a point
        dist_px = view.camera.focal_px * np.abs(m @ l_bar) / norm_xy
        # m = α p0 + β l on the line's plane; α > 0 (in front) and β ≥ 0 (ahead of the start):
        # α |l̄|² = (m × l)·l̄ = m·(l × l̄), β |l̄|² = (p0 × m)·l̄ = m·(l̄ × p0)
        alpha = m @ cross(l, l_bar)
        beta = m @ cross(l_bar, p0)
        on_line |= (dist_px <= 0.5 * view.camera.spacing_px) & (alpha > 0) & (beta >= 0)
    return on_line
