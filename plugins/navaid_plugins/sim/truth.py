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

The polygons are the expensive part of a view's truth (about 1 ms each), so :meth:`SceneTruth.view`
returns a :class:`ViewTruth`: a dict that computes them on first access (both together), so
frames nobody scores cost nothing. The sensed polygon (what the depth sensor can observe) ends at
the floor line at the structured-light camera's depth range (:func:`depth_limit_line`) or at the
ToF camera's range.
"""

from __future__ import annotations

import math
import threading
from typing import Any, Callable

import numba
import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient

from navaid import Intrinsics

from .scene import Scene

__all__ = ["SceneTruth", "ViewTruth", "MAX_RANGE_M", "depth_limit_line"]

MAX_RANGE_M = 10.0
_ARC_STEP = math.radians(0.25)
_EPS_ANGLE = 1e-6


def _edges(fp: np.ndarray) -> np.ndarray:
    return np.stack([fp, np.roll(fp, -1, axis=0)], axis=1)


@numba.njit(cache=True)
def _ray_distances(origin, directions, segments):
    """(K,) distance (m) along each unit ``directions`` (K, 2) row from ``origin`` (2,) to the
    nearest of the ``segments`` (S, 2, 2) it crosses (∞ for none): the ray hits segment
    a + u·e at s with cross(r, e) ≠ 0, s > 1e-9 and u in [0, 1] (1e-9 slack)."""
    out = np.full(directions.shape[0], np.inf)
    for k in range(directions.shape[0]):
        r0, r1 = directions[k, 0], directions[k, 1]
        best = np.inf
        for j in range(segments.shape[0]):
            a0, a1 = segments[j, 0, 0] - origin[0], segments[j, 0, 1] - origin[1]
            e0, e1 = segments[j, 1, 0] - segments[j, 0, 0], segments[j, 1, 1] - segments[j, 0, 1]
            den = r0 * e1 - r1 * e0
            if abs(den) <= 1e-12:
                continue
            u = (a0 * r1 - a1 * r0) / den
            if u < -1e-9 or u > 1 + 1e-9:
                continue
            s = (a0 * e1 - a1 * e0) / den
            if s > 1e-9 and s < best:
                best = s
        out[k] = best
    return out


def _crossings(segment: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(k, 2) points where ``segment`` (2, 2) crosses the ``segments`` (S, 2, 2)."""
    a, e = segment[0], segment[1] - segment[0]
    b, f = segments[:, 0], segments[:, 1] - segments[:, 0]
    den = e[0] * f[:, 1] - e[1] * f[:, 0]
    w = b - a
    ok = np.abs(den) > 1e-12
    den = np.where(ok, den, 1.0)
    s = (w[:, 0] * f[:, 1] - w[:, 1] * f[:, 0]) / den  # along segment
    u = (w[:, 0] * e[1] - w[:, 1] * e[0]) / den  # along each of segments
    hit = ok & (s >= 0) & (s <= 1) & (u >= 0) & (u <= 1)
    return a + s[hit, None] * e


def depth_limit_line(world_from_camera: np.ndarray, depth_m: float) -> np.ndarray | None:
    """(2, 2) world (x, y) ends of the floor (z = 0) line at ``depth_m`` (m) along the optical
    axis of the camera at ``world_from_camera``: the floor points p with f·(p − C) = ``depth_m``
    (f the optical axis, C the camera centre), ±3 ``depth_m`` either side of the line's point
    on the camera's vertical plane of view, so it spans the view; None for a camera looking
    straight down or up."""
    f, c = world_from_camera[:3, 2], world_from_camera[:3, 3]
    fxy = f[:2]
    norm = float(np.hypot(*fxy))
    if norm < 1e-6:
        return None
    # f_xy·(q − c_xy) = depth + f_z·c_z for floor points q: the line's point along f_xy, then ± its direction
    along = (depth_m + f[2] * c[2]) / norm
    mid = c[:2] + along * fxy / norm
    u = np.array([-fxy[1], fxy[0]]) / norm
    return np.array([mid - 3.0 * depth_m * u, mid + 3.0 * depth_m * u])


class ViewTruth(dict):
    """The truth dict of one view whose ``deferred`` entries are computed by ``compute()`` (a
    dict holding them all) on the first read of any of them.

    To every reader it is a plain dict: indexing, ``get``, ``in``, ``len``, iteration, ``keys``/
    ``values``/``items``, ``==``, ``|``, ``copy``, pickling and ``json.dumps`` see every entry
    (iterating or comparing computes the deferred ones; copies and pickles are plain dicts).
    Setting a deferred key before it is computed replaces it. Thread-safe: concurrent readers
    compute once.
    """

    def __init__(self, values: dict[str, Any], deferred: tuple[str, ...], compute: Callable[[], dict[str, Any]]):
        super().__init__(values)
        self._pending = [k for k in deferred if k not in values]
        self._compute = compute
        self._lock = threading.Lock()

    def _resolve(self) -> None:
        if not self._pending:
            return
        with self._lock:
            if not self._pending:
                return
            values = self._compute()
            for k in self._pending:
                super().__setitem__(k, values[k])
            self._pending, self._compute = [], None

    def __getitem__(self, key):
        if key in self._pending:
            self._resolve()
        return super().__getitem__(key)

    def get(self, key, default=None):
        if key in self._pending:
            self._resolve()
        return super().get(key, default)

    def __contains__(self, key) -> bool:
        return key in self._pending or super().__contains__(key)

    def __len__(self) -> int:
        return super().__len__() + len(self._pending)

    def __setitem__(self, key, value) -> None:
        if key in self._pending:
            self._pending.remove(key)
        super().__setitem__(key, value)

    def __delitem__(self, key) -> None:
        if key in self._pending:
            self._pending.remove(key)
            if not super().__contains__(key):
                return
        super().__delitem__(key)

    def update(self, *args, **kwargs) -> None:
        for k, v in dict(*args, **kwargs).items():
            self[k] = v

    def __ior__(self, other):
        self.update(other)
        return self

    def __or__(self, other):
        if not isinstance(other, dict):
            return NotImplemented
        out = self.copy()
        out.update(other)
        return out

    def copy(self) -> dict[str, Any]:
        self._resolve()
        return dict(super().items())

    def __reduce__(self):
        return dict, (self.copy(),)

    def __eq__(self, other) -> bool:
        self._resolve()
        if isinstance(other, ViewTruth):
            other._resolve()
        return super().__eq__(other)

    def __ne__(self, other) -> bool:
        eq = self.__eq__(other)
        return eq if eq is NotImplemented else not eq

    __hash__ = None


def _resolving(name: str):
    method = getattr(dict, name)

    def call(self, *args, **kwargs):
        self._resolve()
        return method(self, *args, **kwargs)

    call.__name__ = name
    call.__doc__ = method.__doc__
    return call


for _name in ("__iter__", "__reversed__", "__repr__", "keys", "values", "items", "pop", "popitem", "setdefault", "clear"):
    setattr(ViewTruth, _name, _resolving(_name))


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

    def visibility_polygon(self, origin, yaw: float, right: float, left: float, max_range_m: float = MAX_RANGE_M,
                           limit: np.ndarray | None = None) -> np.ndarray:
        """(N, 2) free-space polygon from ``origin`` (x, y) for the wedge [yaw − right,
        yaw + left] (rad) out to ``max_range_m``, counter-clockwise; (0, 2) when the origin is
        inside a blocker. ``limit`` (2, 2), when given, is one more blocking segment (the far
        edge of the floor a depth sensor measures), exact at its crossings with the blockers."""
        if limit is None:
            return self.visibility_polygons(origin, yaw, right, left, (max_range_m,))[0]
        o = np.asarray(origin, np.float64)
        limit = np.asarray(limit, np.float64).reshape(1, 2, 2)
        blockers = np.concatenate([self.blockers, limit])
        angles = self._ray_angles(o, yaw, right, left, max_range_m, blockers, _crossings(limit[0], self.blockers))
        r = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        return self._polygon(o, r, _ray_distances(o, r, blockers), max_range_m)

    def visibility_polygons(self, origin, yaw: float, right: float, left: float, ranges_m) -> list[np.ndarray]:
        """:meth:`visibility_polygon` for each range of ``ranges_m`` (m), casting the rays once:
        each range's ray angles are a subset of the largest range's."""
        o = np.asarray(origin, np.float64)
        ranges = [float(r) for r in ranges_m]
        top = max(ranges)
        angles = self._ray_angles(o, yaw, right, left, top, self.blockers)
        r = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (K, 2)
        dist = _ray_distances(o, r, self.blockers)
        out = []
        for max_range_m in ranges:
            if max_range_m == top:
                out.append(self._polygon(o, r, dist, max_range_m))
                continue
            k = np.searchsorted(angles, self._ray_angles(o, yaw, right, left, max_range_m, self.blockers))
            out.append(self._polygon(o, r[k], dist[k], max_range_m))
        return out

    @staticmethod
    def _ray_angles(o: np.ndarray, yaw: float, right: float, left: float, max_range_m: float, seg: np.ndarray,
                    extra: np.ndarray = np.zeros((0, 2))) -> np.ndarray:
        """Sorted absolute ray angles (rad) of the polygon out to ``max_range_m``: the arc every
        0.25° and ±1e-6 rad about every end point of the segments ``seg`` (S, 2, 2) and every
        ``extra`` point (E, 2) in the wedge within the range + 1 m."""
        ends = np.concatenate([seg[:, 0], seg[:, 1], extra]) - o
        ang = np.arctan2(ends[:, 1], ends[:, 0]) - yaw
        ang = (ang + np.pi) % (2 * np.pi) - np.pi
        near = np.hypot(ends[:, 0], ends[:, 1]) < max_range_m + 1.0
        crit = ang[(ang > -right) & (ang < left) & near]
        n_arc = max(2, int(math.ceil((left + right) / _ARC_STEP)) + 1)
        angles = np.unique(np.concatenate([np.linspace(-right, left, n_arc), crit - _EPS_ANGLE, crit + _EPS_ANGLE]))
        return angles[(angles >= -right) & (angles <= left)] + yaw

    def _polygon(self, o: np.ndarray, r: np.ndarray, dist: np.ndarray, max_range_m: float) -> np.ndarray:
        """The polygon of the rays ``r`` (K, 2) from ``o`` ending at ``dist`` (K,) (cut at
        ``max_range_m``), minus the obstacle footprints."""
        pts = o + r * np.minimum(dist, max_range_m)[:, None]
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

    def view(self, world_from_camera: np.ndarray, intr: Intrinsics, sensed_range_m: float | None = None,
             sensed_depth_m: float | None = None) -> ViewTruth:
        """The per-view truth fields for the camera at ``world_from_camera`` (T_world_camera).

        ``free_space_sensed_abs`` is the free space a depth-based method can observe: with
        ``sensed_depth_m`` (a structured-light camera's range along its optical axis) the
        visibility region where the floor is at most that deep (up to the floor line at that depth
        across the view, :func:`depth_limit_line`); with ``sensed_range_m`` (a ToF camera's
        range), the visibility region cut at that distance from the camera's floor point.
        The free-space polygons are computed on first access (see :class:`ViewTruth`)."""
        world_from_camera = np.array(world_from_camera, np.float64)  # a copy: the polygons come later
        rot, t = world_from_camera[:3, :3], world_from_camera[:3, 3]
        normal = rot.T @ np.array([0.0, 0.0, 1.0])
        floor = np.array([*normal, t[2]])
        forward = rot[:, 2]
        yaw = math.atan2(forward[1], forward[0])
        right = math.atan((intr.width - 0.5 - intr.cx) / intr.fx)
        left = math.atan((intr.cx + 0.5) / intr.fx)
        origin = t[:2].copy()
        values = {
            "world_from_camera": world_from_camera,
            "floor_plane_camera": floor,
            "camera_floor_xy": origin,
            "camera_yaw": yaw,
            "fov_half_angles": (right, left),
            "clearance": self.clearance(origin),
        }
        wedge = (origin, yaw, right, left)
        if sensed_depth_m is not None:
            values["sensed_depth_m"] = sensed_depth_m
            limit = depth_limit_line(world_from_camera, sensed_depth_m)

            def polygons() -> dict[str, np.ndarray]:
                return {"free_space_abs": self.visibility_polygon(*wedge),
                        "free_space_sensed_abs": self.visibility_polygon(*wedge, limit=limit)}

            return ViewTruth(values, ("free_space_abs", "free_space_sensed_abs"), polygons)
        deferred = ("free_space_abs",)
        ranges = (MAX_RANGE_M,)
        if sensed_range_m is not None:
            values["sensed_range_m"] = sensed_range_m
            deferred += ("free_space_sensed_abs",)
            ranges += (sensed_range_m,)

        def polygons() -> dict[str, np.ndarray]:
            return dict(zip(deferred, self.visibility_polygons(*wedge, ranges)))

        return ViewTruth(values, deferred, polygons)
