"""Floorplans: walls as 2D segments and named destinations, and shortest paths on them.

File formats (the CRC paper §VII assumes a known floorplan and start pose):

* YAML (as ``navaid sim floorplan SCENE`` writes it)::

      walls: [[[x0, y0], [x1, y1]], ...]      # m, plan frame
      destinations: {room-b: [x, y], ...}     # m
      start: [x, y, yaw]                      # optional; yaw in rad, 0 = +x, counter-clockwise

* GeoJSON: a FeatureCollection whose ``LineString``/``MultiLineString``/``Polygon`` features are
  walls (coordinates in metres) and whose ``Point`` features with a ``name`` property are
  destinations (a point named ``start`` with a ``yaw`` property is the start pose).

Paths: grid A* (8-connected, octile heuristic) on an occupancy grid of the walls inflated by the
user's clearance radius, then shortened by line-of-sight (string pulling) so the path runs
straight between corners.
"""

from __future__ import annotations

import heapq
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from navaid.geometry import point_segment_distance, points_in_polygon

__all__ = ["Floorplan", "FloorplanError", "load_floorplan", "plan_path", "OccupancyGrid", "segments_cross", "near_polygons"]


class FloorplanError(ValueError):
    """A floorplan file cannot be read, or no path exists."""


@dataclass
class Floorplan:
    """Walls (N, 2, 2) m, destinations {name: (2,)} m, optional start (x, y, yaw rad)."""

    walls: np.ndarray
    destinations: dict[str, np.ndarray]
    start: np.ndarray | None = None
    source: str = ""
    grids: dict[float, "OccupancyGrid"] = field(default_factory=dict, repr=False)

    def wall_faces(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(a, b) endpoints of every wall segment (each side of a thick wall is its own segment)."""
        return [(w[0], w[1]) for w in self.walls]

    def grid(self, clearance_m: float, resolution_m: float = 0.1) -> "OccupancyGrid":
        key = (round(clearance_m, 3), round(resolution_m, 3))
        if key not in self.grids:
            self.grids[key] = OccupancyGrid(self.walls, clearance_m, resolution_m)
        return self.grids[key]


def _from_geojson(data: dict, source: str) -> Floorplan:
    walls, dests, start = [], {}, None
    for feat in data.get("features", []):
        geom = feat.get("geometry") or {}
        props = feat.get("properties") or {}
        kind, coords = geom.get("type"), geom.get("coordinates")
        lines = []
        if kind == "LineString":
            lines = [coords]
        elif kind in ("MultiLineString", "Polygon"):
            lines = coords
        elif kind == "Point":
            name = props.get("name")
            if name == "start":
                start = np.array([coords[0], coords[1], float(props.get("yaw", 0.0))])
            elif name:
                dests[str(name)] = np.asarray(coords[:2], float)
            continue
        for line in lines:
            pts = np.asarray(line, float)[:, :2]
            walls += [pts[i : i + 2] for i in range(len(pts) - 1)]
    return Floorplan(np.asarray(walls, float).reshape(-1, 2, 2), dests, start, source)


def load_floorplan(path: str | Path) -> Floorplan:
    """Read a YAML or GeoJSON floorplan; FloorplanError with the file name on any problem."""
    path = Path(path)
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() in (".json", ".geojson") else yaml.safe_load(text)
        if isinstance(data, dict) and data.get("type") == "FeatureCollection":
            plan = _from_geojson(data, str(path))
        else:
            walls = np.asarray(data.get("walls", []), float).reshape(-1, 2, 2)
            dests = {str(k): np.asarray(v, float)[:2] for k, v in (data.get("destinations") or {}).items()}
            start = np.asarray(data["start"], float)[:3] if data.get("start") is not None else None
            plan = Floorplan(walls, dests, start, str(path))
    except (OSError, ValueError, TypeError, KeyError, AttributeError, yaml.YAMLError) as exc:
        raise FloorplanError(f"{path}: not a floorplan ({type(exc).__name__}: {exc})") from None
    if len(plan.walls) == 0:
        raise FloorplanError(f"{path}: the floorplan has no walls")
    return plan


class OccupancyGrid:
    """Cells within ``clearance_m`` of a wall are blocked. Cell (i, j) centre = origin + (j, i)·res."""

    def __init__(self, walls: np.ndarray, clearance_m: float, resolution_m: float):
        self.res = resolution_m
        lo = walls.reshape(-1, 2).min(0) - clearance_m - 1.0
        hi = walls.reshape(-1, 2).max(0) + clearance_m + 1.0
        self.origin = lo
        self.shape = (int(math.ceil((hi[1] - lo[1]) / self.res)) + 1, int(math.ceil((hi[0] - lo[0]) / self.res)) + 1)
        ys, xs = np.mgrid[0 : self.shape[0], 0 : self.shape[1]]
        centres = np.stack([lo[0] + xs * self.res, lo[1] + ys * self.res], -1).reshape(-1, 2)
        dist = np.full(len(centres), np.inf)
        for a, b in walls:
            dist = np.minimum(dist, point_segment_distance(centres, a, b))
        self.clearance = dist.reshape(self.shape)
        self.blocked = self.clearance < clearance_m

    def with_obstacles(self, footprints: list[np.ndarray], clearance_m: float) -> "OccupancyGrid":
        """A copy whose cells within ``clearance_m`` of any obstacle footprint (M, 2) are blocked
        too (the obstacles seen on the way, which the floorplan does not have)."""
        grid = object.__new__(OccupancyGrid)
        grid.__dict__.update(self.__dict__)
        grid.blocked = self.blocked.copy()
        for fp in footprints:
            i0, j0 = self.cell(fp.min(axis=0) - clearance_m)
            i1, j1 = self.cell(fp.max(axis=0) + clearance_m)
            ys, xs = np.mgrid[i0 : i1 + 1, j0 : j1 + 1]
            centres = np.stack([self.origin[0] + xs * self.res, self.origin[1] + ys * self.res], -1).reshape(-1, 2)
            near = near_polygons(centres, [fp], clearance_m)
            grid.blocked[i0 : i1 + 1, j0 : j1 + 1] |= near.reshape(ys.shape)
        return grid

    def cell(self, p: np.ndarray) -> tuple[int, int]:
        j = int(round((p[0] - self.origin[0]) / self.res))
        i = int(round((p[1] - self.origin[1]) / self.res))
        return min(max(i, 0), self.shape[0] - 1), min(max(j, 0), self.shape[1] - 1)

    def centre(self, c: tuple[int, int]) -> np.ndarray:
        return self.origin + np.array([c[1], c[0]], float) * self.res

    def free(self, c: tuple[int, int]) -> bool:
        return 0 <= c[0] < self.shape[0] and 0 <= c[1] < self.shape[1] and not self.blocked[c]

    def nearest_free(self, c: tuple[int, int]) -> tuple[int, int] | None:
        """The free cell nearest ``c`` (breadth-first), None when there is none."""
        if self.free(c):
            return c
        free = np.argwhere(~self.blocked)
        if len(free) == 0:
            return None
        k = int(np.argmin(((free - np.array(c)) ** 2).sum(1)))
        return int(free[k, 0]), int(free[k, 1])

    def line_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        n = max(2, int(np.linalg.norm(b - a) / (self.res * 0.5)) + 1)
        return all(self.free(self.cell(a + (b - a) * s)) for s in np.linspace(0.0, 1.0, n))


def plan_path(grid: OccupancyGrid, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Shortest path (M, 2) from ``start`` to ``goal`` (m, plan frame) that keeps the grid's
    clearance from walls: A* then line-of-sight shortening. FloorplanError when none exists."""
    s = grid.nearest_free(grid.cell(start))
    g = grid.nearest_free(grid.cell(goal))
    if s is None or g is None:
        raise FloorplanError("the floorplan has no free space for the user's clearance")
    steps = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0), (-1, -1, math.sqrt(2)), (-1, 1, math.sqrt(2)), (1, -1, math.sqrt(2)), (1, 1, math.sqrt(2))]

    def h(c):
        di, dj = abs(c[0] - g[0]), abs(c[1] - g[1])
        return (di + dj) + (math.sqrt(2) - 2) * min(di, dj)

    cost = {s: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(h(s), 0.0, s)]
    while heap:
        _, c_cost, c = heapq.heappop(heap)
        if c == g:
            break
        if c_cost > cost.get(c, math.inf):
            continue
        for di, dj, w in steps:
            n = (c[0] + di, c[1] + dj)
            if not grid.free(n):
                continue
            if di and dj and not (grid.free((c[0] + di, c[1])) and grid.free((c[0], c[1] + dj))):
                continue  # no corner cutting
            new = c_cost + w
            if new < cost.get(n, math.inf):
                cost[n] = new
                parent[n] = c
                heapq.heappush(heap, (new + h(n), new, n))
    if g not in cost:
        raise FloorplanError("no path to the destination keeps the user's clearance from the walls")
    cells = [g]
    while cells[-1] != s:
        cells.append(parent[cells[-1]])
    points = [np.asarray(start, float)] + [grid.centre(c) for c in reversed(cells)] + [np.asarray(goal, float)]
    shortened = [points[0]]
    k = 0
    while k < len(points) - 1:
        nxt = len(points) - 1
        while nxt > k + 1 and not grid.line_free(points[k], points[nxt]):
            nxt -= 1
        shortened.append(points[nxt])
        k = nxt
    return np.asarray(shortened)


def segments_cross(p: np.ndarray, ends: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """(K,) bool: whether the segment from ``p`` (2,) to each of ``ends`` (K, 2) crosses or touches
    any wall segment of ``walls`` (N, 2, 2) (m, one frame)."""
    p = np.asarray(p, float)
    r = np.asarray(ends, float).reshape(-1, 2) - p  # (K, 2)
    a = walls[:, 0] - p  # (N, 2)
    e = walls[:, 1] - walls[:, 0]
    den = r[:, None, 0] * e[None, :, 1] - r[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / den  # along the segment
        u = (a[None, :, 0] * r[:, None, 1] - a[None, :, 1] * r[:, None, 0]) / den  # along the wall
    hit = (np.abs(den) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (u >= 0.0) & (u <= 1.0)
    return hit.any(axis=1)


def near_polygons(points: np.ndarray, polygons: list[np.ndarray], distance_m: float) -> np.ndarray:
    """(N,) bool: whether each of the (N, 2) points is inside, or within ``distance_m`` of, any of
    the ``polygons`` (each (M, 2), same frame, m)."""
    points = np.asarray(points, float).reshape(-1, 2)
    near = np.zeros(len(points), bool)
    for poly in polygons:
        poly = np.asarray(poly, float)
        near |= points_in_polygon(points, poly)
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            near |= point_segment_distance(points, a, b) < distance_m
    return near
