"""Wall-Obstacles mode: walls and obstacles lit by their distance (nearer = brighter).

For each phosphene ray the nearest of (our combination; the paper leaves the coding open):

* the ``obstacles`` of the state, each a vertical prism (its floor footprint, from the floor up to
  its height), hit by Cyrus–Beck clipping of the absolute-frame ray;
* the ``walls`` of the state (vertical planes in the absolute frame, unbounded sideways as
  WallPlane gives them, from the floor up to head height);
* the depth image's points that are neither floor (within ``floor_tolerance_m`` of the floor
  plane) nor above the head (:data:`~.scene_view.HEAD_CLEARANCE_M` over the camera, the paper's
  obstacle cut-off), averaged over the phosphene's pixel box: this is how walls and undetected obstacles appear when the scene
  plugins only give the floor.

Distances are along the ray from the camera centre (m) and coded by
:func:`~.intensity.distance_to_intensity`.
"""

from __future__ import annotations

import numpy as np

from .config import PhospheneConfig
from .intensity import distance_to_intensity
from .plucker import convex_hull_ccw
from .scene_view import HEAD_CLEARANCE_M, SceneView
from .virtual_camera import ImageBoxes

__all__ = ["wall_obstacles", "obstacle_distances", "non_floor_depth_distances"]


def obstacle_distances(view: SceneView) -> np.ndarray:
    """(N,) distance (m) along each phosphene ray to the nearest obstacle prism or wall plane of
    the state (inf where none; both need the floor, which they stand on)."""
    n = len(view.camera)
    best = np.full(n, np.inf)
    if view.rays_abs is None:
        return best
    xi = view.rays_abs[:, :3]
    ray_len = np.linalg.norm(xi, axis=1)
    C = view.camera_centre_abs
    plane = view.floor_plane_abs
    for ob in view.state.obstacles if plane is not None and view.state.obstacles else ():
        hull = convex_hull_ccw(np.asarray(ob.footprint_abs, dtype=np.float64))
        if len(hull) < 3:
            continue
        cx, cy = hull.mean(axis=0)
        z0 = -(plane[0] * cx + plane[1] * cy + plane[3]) / plane[2]  # floor under the obstacle
        t_in = np.zeros(n)
        t_out = np.full(n, np.inf)
        ok = np.ones(n, bool)
        edges = np.roll(hull, -1, axis=0) - hull
        normals = np.column_stack([edges[:, 1], -edges[:, 0], np.zeros(len(hull))])  # outward (CCW)
        points = np.column_stack([hull, np.full(len(hull), z0)])
        normals = np.vstack([normals, [0, 0, -1.0], [0, 0, 1.0]])
        points = np.vstack([points, [cx, cy, z0], [cx, cy, z0 + ob.height]])
        for nrm, p in zip(normals, points):
            num = nrm @ (p - C)  # inside: nrm·(X − p) ≤ 0 with X = C + t ξ
            den = xi @ nrm
            parallel = np.abs(den) < 1e-12
            ok &= ~(parallel & (num < 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = num / den
            t_in = np.where(~parallel & (den < 0), np.maximum(t_in, t), t_in)
            t_out = np.where(~parallel & (den > 0), np.minimum(t_out, t), t_out)
        hit = ok & (t_in <= t_out) & (t_out > 0)
        best = np.where(hit, np.minimum(best, t_in * ray_len), best)
    if plane is not None and view.state.walls:
        top = view.camera_height_m + HEAD_CLEARANCE_M
        for wall in view.state.walls:
            u = np.asarray(wall.plane_abs, dtype=np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = -(u[:3] @ C + u[3]) / (xi @ u[:3])
            # the wall stands on the floor up to head height: hits below the floor (the ray went
            # through the floor first) or above the head do not count
            height = (C + t[:, None] * xi) @ plane[:3] + plane[3]
            ok = (t > 0) & np.isfinite(t) & (height > 0.0) & (height < top)
            best = np.where(ok, np.minimum(best, t * ray_len), best)
    return best


def non_floor_depth_distances(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    """(N,) mean distance (m) along each phosphene ray of the depth pixels in its box that are
    not floor and not above the head (NaN where none; all NaN without depth). Without a floor
    plane every valid depth pixel counts."""
    if boxes is None:
        return np.full(len(view.camera), np.nan)
    mask = view.non_floor_pixels(boxes.intrinsics, cfg.floor_tolerance_m)
    if mask is None:
        return np.full(len(view.camera), np.nan)
    depth = view.state.frame.depth
    mean_depth = boxes.mean(depth, mask.astype(np.float32))
    return mean_depth * np.linalg.norm(view.camera.rays_camera, axis=1)


def wall_obstacles(view: SceneView, cfg: PhospheneConfig, boxes: ImageBoxes | None) -> np.ndarray:
    """(N,) intensities of the Wall-Obstacles mode."""
    d = obstacle_distances(view)
    from_depth = non_floor_depth_distances(view, cfg, boxes)
    d = np.fmin(d, from_depth)
    d[np.isinf(d)] = np.nan
    return distance_to_intensity(d, cfg.min_range_m, cfg.max_range_m, cfg.levels)
