"""Ground truth of a sim scene and of each view (the sim ground-truth contract).

Static (per scene, :class:`SceneTruth`): the ``walls`` (floor-plan edges of every wall box that
starts below the clearance height, so door lintels do not close doorways), the ``obstacles``
(items standing on or sunk into the floor, one per stair step), the 2D blockers of the free space
(those walls and obstacle footprints) and the ``floorplan``.

Per view (:meth:`SceneTruth.view`): the floor plane in the camera frame, the true free-space
polygon and the walker's clearance. The free-space polygon (``free_space_abs``, world = absolute
frame, counter-clockwise) is the region visible in 2D from the camera's floor projection o, within
the camera's horizontal field of view (the wedge at o between the floor directions of the image's
left and right edges, ignoring pitch) and 10 m of o, blocked by the walls and the obstacle
footprints, minus those footprints. It is exact up to 1e-6 rad at the blockers' corners; the
10 m arc is sampled every 0.25°.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient

from navaid import Intrinsics

from .scene import Scene

__all__ = ["SceneTruth", "MAX_RANGE_M"]

MAX_RANGE_M = 10.0
_ARC_STEP = math.radians(0.25)
_EPS_ANGLE = 1e-6


def _edges(fp: np.ndarray) -> np.ndarray:
    return np.stack([fp, np.roll(fp, -1, axis=0)], axis=1)


class SceneTruth:
    """Static truth of ``scene`` and the per-view computation; see the module docstring."""

    def __init__(self, scene: Scene):
        self.scene = scene
        ids = scene.item_label_ids()
        clear = scene.clearance_height
        walls: list[np.ndarray] = []
        wall_polys: list[np.ndarray] = []
        self.obstacles: list[dict[str, Any]] = []
        for k, item in enumerate(scene.items):
            if item.role == "wall":
                for box in item.boxes:
                    if box.z_min < clear:
                        fp = box.footprint()
                        wall_polys.append(fp)
                        walls.extend(_edges(fp))
            elif item.role == "obstacle":
                parts = [(b.footprint(), b.z_min, b.z_max) for b in item.boxes] if item.footprint_each else [
                    (item.footprint(), item.z_min, item.z_max)
                ]
                for fp, z0, z1 in parts:
                    if z0 >= clear:
                        continue
                    self.obstacles.append(
                        {"label": item.label, "footprint_abs": fp, "height": float(z1), "z_min": float(z0),
                         "id": ids[k][0], "name": item.name}
                    )
        self.walls = [np.asarray(w, np.float64) for w in walls]
        obstacle_polys = [o["footprint_abs"] for o in self.obstacles]
        segs = [*walls, *(e for fp in obstacle_polys for e in _edges(fp))]
        self.blockers = np.asarray(segs, np.float64).reshape(-1, 2, 2)
        self._footprints = shapely.union_all([Polygon(p) for p in obstacle_polys]) if obstacle_polys else Polygon()
        self._solid = shapely.union_all([Polygon(p) for p in [*wall_polys, *obstacle_polys]])
        shapely.prepare(self._solid)
        self.floorplan = {
            "scene": scene.name,
            "walls": [w.tolist() for w in self.walls],
            "destinations": {k: [float(v[0]), float(v[1])] for k, v in scene.destinations.items()},
            "start": [float(scene.start[0]), float(scene.start[1]), float(scene.start[2])],
        }

    # -- per view ------------------------------------------------------------------------------
    def clearance(self, xy) -> float:
        """Distance (m) from the floor point ``xy`` to the nearest wall or obstacle footprint
        (0 inside one)."""
        return float(self._solid.distance(Point(float(xy[0]), float(xy[1]))))

    def visibility_polygon(self, origin, yaw: float, right: float, left: float, max_range_m: float = MAX_RANGE_M) -> np.ndarray:
        """(N, 2) free-space polygon from ``origin`` (x, y) for the wedge [yaw − right,
        yaw + left] (rad) out to ``max_range_m``, counter-clockwise; (0, 2) when the origin is
        inside a blocker."""
        o = np.asarray(origin, np.float64)
        seg = self.blockers
        a, e = seg[:, 0] - o, seg[:, 1] - seg[:, 0]
        ends = np.concatenate([seg[:, 0], seg[:, 1]]) - o
        ang = np.arctan2(ends[:, 1], ends[:, 0]) - yaw
        ang = (ang + np.pi) % (2 * np.pi) - np.pi
        near = np.hypot(ends[:, 0], ends[:, 1]) < max_range_m + 1.0
        crit = ang[(ang > -right) & (ang < left) & near]
        n_arc = max(2, int(math.ceil((left + right) / _ARC_STEP)) + 1)
        angles = np.unique(np.concatenate([np.linspace(-right, left, n_arc), crit - _EPS_ANGLE, crit + _EPS_ANGLE]))
        angles = angles[(angles >= -right) & (angles <= left)] + yaw
        r = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (K, 2)
        den = r[:, None, 0] * e[None, :, 1] - r[:, None, 1] * e[None, :, 0]  # cross(r, e)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den
            u = (a[None, :, 0] * r[:, None, 1] - a[None, :, 1] * r[:, None, 0]) / den
        ok = (np.abs(den) > 1e-12) & (s > 1e-9) & (u >= -1e-9) & (u <= 1 + 1e-9)
        dist = np.where(ok, s, np.inf).min(axis=1) if len(seg) else np.full(len(angles), np.inf)
        dist = np.minimum(dist, max_range_m)
        pts = o + r * dist[:, None]
        poly = Polygon(np.vstack([o, pts])).buffer(0)
        if not self._footprints.is_empty:
            poly = poly.difference(self._footprints)
        if poly.is_empty:
            return np.zeros((0, 2))
        if poly.geom_type != "Polygon":
            poly = max(poly.geoms, key=lambda g: g.area if g.geom_type == "Polygon" else 0.0)
            if poly.geom_type != "Polygon":
                return np.zeros((0, 2))
        poly = orient(poly.simplify(1e-6), 1.0)
        return np.asarray(poly.exterior.coords, np.float64)[:-1]

    def view(self, world_from_camera: np.ndarray, intr: Intrinsics, sensed_range_m: float | None = None) -> dict[str, Any]:
        """The per-view truth fields for the camera at ``world_from_camera`` (T_world_camera).

        With ``sensed_range_m`` (the depth sensor's range), ``free_space_sensed_abs`` is the same
        visibility region cut at that range: the free space a depth-based method can observe."""
        rot, t = world_from_camera[:3, :3], world_from_camera[:3, 3]
        normal = rot.T @ np.array([0.0, 0.0, 1.0])
        floor = np.array([*normal, t[2]])
        forward = rot[:, 2]
        yaw = math.atan2(forward[1], forward[0])
        right = math.atan((intr.width - 0.5 - intr.cx) / intr.fx)
        left = math.atan((intr.cx + 0.5) / intr.fx)
        return {
            "world_from_camera": world_from_camera.copy(),
            "floor_plane_camera": floor,
            "free_space_abs": self.visibility_polygon(t[:2], yaw, right, left),
            "camera_floor_xy": t[:2].copy(),
            "camera_yaw": yaw,
            "fov_half_angles": (right, left),
            "clearance": self.clearance(t[:2]),
            **(
                {"free_space_sensed_abs": self.visibility_polygon(t[:2], yaw, right, left, sensed_range_m), "sensed_range_m": sensed_range_m}
                if sensed_range_m is not None
                else {}
            ),
        }
