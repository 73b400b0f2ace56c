"""Floorplan wayfinding (CRC paper §II and §VII): a known start pose and heading, a shortest path
to a named destination, progress from the odometry, drift reset by matching detected walls to the
floorplan's walls, arrival.

Frames: the *plan* frame is the floorplan's; the *absolute* frame is navaid's (Manhattan, z up,
origin and yaw from the first frame). T_plan_abs is a planar rigid transform (rotation φ,
translation t) fixed at the first frame from the start pose: φ = start yaw − the camera's facing in
the absolute frame, snapped to a multiple of 90° when within ``snap_deg`` (both frames are
Manhattan-aligned), and t = start − R(φ)·(first position).

Obstacles: the floorplan has walls only. When the path's next 3 m pass within the user's half
width + 0.1 m of an obstacle footprint seen on the way (the guidance's obstacle memory), the path
is planned again from the user's position on the grid with those footprints blocked too (with the
same clearance as the walls); when that grid has no way through, or only one more than
``max_detour_m`` (3 m) longer than the remaining path (a phantom obstacle, a noisy box at a
corridor's corner once sent the walker 22 m the other way round the ring), the path is kept and
the free-space corridor does the steering.

Wall matching (the paper's §VII resets the drift of the dead-reckoned position with the walls it
detects): a detected vertical wall n·x + d = 0 (absolute frame, n pointing to the side it was seen
from) becomes a line n·x + c = 0 in the plan frame. Data association, per detected wall:

1. only walls at least ``min_wall_extent_m`` long are used (furniture sides, boxes, cabinets and
   monitors are shorter and are not on the floorplan);
2. the candidates are the floorplan faces parallel to it (within ``match_angle_deg``) written as
   n·x + e = 0 with the user on their positive side, whose offset gap c − e is within
   ``match_distance_m``;
3. a candidate must be visible from the believed position: some point of the face within
   ``wall_range_m`` is reached by a straight segment that crosses no other floorplan wall (so the
   far face of a thick wall, or a wall behind another, is never matched);
4. the visible candidate with the smallest gap is the match.

The matched gaps give a shift of t along each plan axis: their extent-weighted mean, times ``gain``
(a share of the offset corrected per frame, so single noisy frames do not jump the estimate);
an axis whose gaps disagree by more than ``match_spread_m`` in one frame is ambiguous and not
corrected. Faces are single sides of the floorplan's walls, so a thick wall offers both faces.

Interpretation choices (the paper does not give the matching rule): the gating, visibility and
weighting above; one correction per plan axis and frame, so a corridor's two walls do not pull in
opposite directions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .floorplan import Floorplan, FloorplanError, near_polygons, plan_path, segments_cross
from .heading import wrap

__all__ = ["Navigator", "NavigationStep", "spoken_distance"]

_WORDS = ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
          "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen", "nineteen", "twenty"]


def spoken_distance(metres: float) -> str:
    """'two metres', 'one metre' (rounded to whole metres, at least one)."""
    n = max(1, int(round(metres)))
    word = _WORDS[n] if n < len(_WORDS) else str(n)
    return f"{word} metre" if n == 1 else f"{word} metres"


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


@dataclass
class NavigationStep:
    """What the navigator says for one frame: heading (abs frame, rad), the look-ahead point and
    the destination (abs frame, m), the remaining path length (m), the instruction, arrival, and the
    position correction applied by wall matching this frame (m, plan frame)."""

    heading: float
    target_abs: np.ndarray
    destination_abs: np.ndarray
    remaining_m: float
    instruction: str
    arrived: bool
    correction: np.ndarray


class Navigator:
    """Guides along a floorplan path to ``destination``."""

    def __init__(
        self,
        plan: Floorplan,
        destination: str,
        clearance_m: float = 0.45,
        look_ahead_m: float = 1.0,
        arrive_radius_m: float = 0.3,
        replan_distance_m: float = 1.0,
        snap_deg: float = 20.0,
        match_angle_deg: float = 8.0,
        match_distance_m: float = 0.4,
        min_wall_extent_m: float = 1.0,
        wall_range_m: float = 5.0,
        match_spread_m: float = 0.25,
        gain: float = 0.3,
        wall_matching: bool = True,
        start: np.ndarray | None = None,
        half_width_m: float = 0.3,
        obstacle_margin_m: float = 0.1,
        obstacle_check_m: float = 3.0,
        replan_every: int = 5,
        max_detour_m: float = 3.0,
    ):
        if destination not in plan.destinations:
            raise ValueError(f"destination {destination!r} is not in {plan.source} (it has: {', '.join(sorted(plan.destinations)) or 'none'})")
        start = start if start is not None else plan.start
        if start is None:
            raise ValueError(f"{plan.source} has no start pose; give `start: [x, y, yaw_deg]` in the guidance config")
        self.plan = plan
        self.goal = np.asarray(plan.destinations[destination], float)
        self.start = np.asarray(start, float)
        self.grid = plan.grid(clearance_m)
        self.clearance_m = clearance_m
        self.half_width_m = half_width_m
        self.obstacle_margin_m = obstacle_margin_m
        self.obstacle_check_m = obstacle_check_m
        self.replan_every = replan_every
        self.max_detour_m = max_detour_m
        self._since_replan = replan_every  # frames since the last replan
        self.replans = 0
        self.look_ahead_m = look_ahead_m
        self.arrive_radius_m = arrive_radius_m
        self.replan_distance_m = replan_distance_m
        self.snap = math.radians(snap_deg)
        self.match_cos = math.cos(math.radians(match_angle_deg))
        self.match_distance_m = match_distance_m
        self.min_wall_extent_m = min_wall_extent_m
        self.wall_range_m = wall_range_m
        self.match_spread_m = match_spread_m
        self.gain = gain
        self.wall_matching = wall_matching
        self.phi: float | None = None
        self.t = np.zeros(2)
        self.path: np.ndarray | None = None
        self.arrived = False
        self.corrections = 0
        #: the user's latest estimated position (m, plan frame)
        self.position_plan: np.ndarray | None = None
        faces = np.asarray(plan.walls, float)
        d = faces[:, 1] - faces[:, 0]
        length = np.linalg.norm(d, axis=1)
        keep = length > 0.3
        self.faces = faces[keep]
        self.face_dir = d[keep] / length[keep, None]
        self.face_normal = np.stack([-self.face_dir[:, 1], self.face_dir[:, 0]], 1)
        self.face_offset = -(self.face_normal * self.faces[:, 0]).sum(1)  # n·x + c = 0

    # -- frames ----------------------------------------------------------------------------
    def align(self, position_abs: np.ndarray, facing_abs: float) -> None:
        """Fix T_plan_abs from the start pose and the first absolute pose."""
        phi = wrap(self.start[2] - facing_abs)
        quarter = round(phi / (math.pi / 2)) * (math.pi / 2)
        if abs(wrap(phi - quarter)) <= self.snap:
            phi = quarter
        self.phi = phi
        self.t = self.start[:2] - _rot(phi) @ np.asarray(position_abs, float)
        self.path = plan_path(self.grid, self.start[:2], self.goal)

    def to_plan(self, p_abs: np.ndarray) -> np.ndarray:
        return _rot(self.phi) @ np.asarray(p_abs, float) + self.t

    def to_plan_polygon(self, polygon_abs: np.ndarray) -> np.ndarray:
        return np.asarray(polygon_abs, float)[:, :2] @ _rot(self.phi).T + self.t

    def to_abs(self, p_plan: np.ndarray) -> np.ndarray:
        return _rot(-self.phi) @ (np.asarray(p_plan, float) - self.t)

    # -- wall matching ---------------------------------------------------------------------
    def _face_visible(self, k: int, p: np.ndarray) -> bool:
        """Whether some point of face ``k`` within ``wall_range_m`` of ``p`` (plan frame) is seen
        from ``p`` past every other floorplan wall; samples every 0.5 m along the face."""
        a, b = self.faces[k]
        length = float(np.linalg.norm(b - a))
        s = np.clip(np.append(np.arange(0.0, length, 0.5), length), 0.0, length)
        points = a + s[:, None] * self.face_dir[k]
        points = points[np.linalg.norm(points - p, axis=1) <= self.wall_range_m]
        if len(points) == 0:
            return False
        # stop 2 cm short of the face so that the face itself and its corners do not block
        to = points - p
        dist = np.linalg.norm(to, axis=1, keepdims=True)
        ends = p + to * np.clip((dist - 0.02) / np.maximum(dist, 1e-9), 0.0, 1.0)
        return bool((~segments_cross(p, ends, self.plan.walls)).any())

    def match_walls(self, walls, position_plan: np.ndarray) -> np.ndarray:
        """Shift δ of t (m, plan frame) from the detected walls (WallPlane list, absolute frame);
        see the module docstring for the data association.

        A detected line n·x + c = 0 (plan frame, unit n) moves to n·x + (c − n·δ) = 0 when every
        position shifts by δ; it should lie on its matched face n·x + e = 0, so n·δ = c − e.
        """
        if not self.wall_matching or not walls:
            return np.zeros(2)
        R = _rot(self.phi)
        p = np.asarray(position_plan, float)
        per_axis: dict[int, list[tuple[float, float]]] = {0: [], 1: []}
        for wall in walls:
            if wall.extent_m < self.min_wall_extent_m:
                continue
            plane = np.asarray(wall.plane_abs, float)
            norm = float(np.linalg.norm(plane[:2]))
            if norm < 0.9:  # not a vertical wall
                continue
            n = R @ (plane[:2] / norm)
            c = plane[3] / norm - n @ self.t
            cos = self.face_normal @ n
            e = self.face_offset * np.sign(cos)  # each face written with its normal along n
            gap = c - e
            candidates = (np.abs(cos) >= self.match_cos) & (np.abs(gap) <= self.match_distance_m) & ((self.face_normal * np.sign(cos)[:, None]) @ p + e > 0.0)
            for k in np.flatnonzero(candidates)[np.argsort(np.abs(gap[candidates]))]:
                if self._face_visible(int(k), p):
                    axis = int(np.argmax(np.abs(n)))
                    per_axis[axis].append((float(gap[k]) * float(np.sign(n[axis])), float(wall.extent_m)))
                    break
        delta = np.zeros(2)
        for axis, matches in per_axis.items():
            if not matches:
                continue
            shifts = np.array([m[0] for m in matches])
            if np.ptp(shifts) > self.match_spread_m:
                continue  # the walls of this axis disagree: ambiguous frame
            weights = np.array([m[1] for m in matches])
            delta[axis] = self.gain * float(np.average(shifts, weights=weights))
        return delta

    # -- per frame -------------------------------------------------------------------------
    def _blocked_ahead(self, path: np.ndarray, cum: np.ndarray, s_here: float, footprints: list[np.ndarray]) -> bool:
        """Whether the path's next ``obstacle_check_m`` pass within the user's half width plus
        ``obstacle_margin_m`` of an obstacle footprint (plan frame)."""
        s = np.arange(s_here, min(s_here + self.obstacle_check_m, cum[-1]), 0.1)
        if len(s) == 0 or not footprints:
            return False
        points = np.array([self._point_at(path, cum, v) for v in s])
        return bool(near_polygons(points, footprints, self.half_width_m + self.obstacle_margin_m).any())

    def _replan(self, p: np.ndarray, footprints: list[np.ndarray], max_length_m: float = math.inf) -> bool:
        """A new path from ``p`` round the walls and the ``footprints`` (plan frame); False (the
        path unchanged) when none exists or it is longer than ``max_length_m``: a phantom
        obstacle, or a noisy box at a corner, must not send the user the long way round."""
        grid = self.grid.with_obstacles(footprints, self.clearance_m) if footprints else self.grid
        try:
            path = plan_path(grid, p, self.goal)
        except FloorplanError:
            return False
        if np.linalg.norm(np.diff(path, axis=0), axis=1).sum() > max_length_m:
            return False
        self.path = path
        self.replans += 1
        return True

    def step(self, position_abs: np.ndarray, walls=None, obstacles_abs: list[np.ndarray] | None = None) -> NavigationStep:
        """Guidance for the user at ``position_abs`` (m, absolute frame); ``walls`` (WallPlane
        list, absolute frame) for wall matching, ``obstacles_abs`` (footprints (M, 2), absolute
        frame) to plan round."""
        p = self.to_plan(position_abs)
        delta = self.match_walls(walls, p)
        if np.any(delta):
            self.t = self.t + delta
            self.corrections += 1
            p = self.to_plan(position_abs)
        self.position_plan = p
        path = self.path
        seg_a, seg_b = path[:-1], path[1:]
        d = seg_b - seg_a
        L = np.linalg.norm(d, axis=1)
        s_local = np.clip(((p - seg_a) * d).sum(1) / np.maximum(L**2, 1e-12), 0.0, 1.0)
        closest = seg_a + s_local[:, None] * d
        dist = np.linalg.norm(closest - p, axis=1)
        k = int(np.argmin(dist))
        footprints = [self.to_plan_polygon(fp) for fp in obstacles_abs or []]
        self._since_replan += 1
        # off the path: plan again (when no path exists, the estimate is off the map: keep the old one)
        if dist[k] > self.replan_distance_m and not self.arrived and self._replan(p, footprints):
            self._since_replan = 0
            return self.step(position_abs, None, None)
        cum = np.concatenate([[0.0], np.cumsum(L)])
        s_here = cum[k] + s_local[k] * L[k]
        if (not self.arrived and self._since_replan >= self.replan_every and self._blocked_ahead(path, cum, s_here, footprints)):
            self._since_replan = 0
            if self._replan(p, footprints, float(cum[-1] - s_here) + self.max_detour_m):
                return self.step(position_abs, None, None)
        remaining = float(cum[-1] - s_here)
        to_goal = float(np.linalg.norm(self.goal - p))
        if to_goal <= self.arrive_radius_m:
            self.arrived = True
        target = self._point_at(path, cum, min(s_here + self.look_ahead_m, cum[-1]))
        heading_plan = math.atan2(target[1] - p[1], target[0] - p[0]) if np.linalg.norm(target - p) > 1e-6 else self.start[2]
        instruction = "destination reached" if self.arrived else self._instruction(path, cum, s_here, remaining)
        return NavigationStep(
            heading=wrap(heading_plan - self.phi),
            target_abs=self.to_abs(target),
            destination_abs=self.to_abs(self.goal),
            remaining_m=0.0 if self.arrived else max(remaining, to_goal if k == len(L) - 1 else remaining),
            instruction=instruction,
            arrived=self.arrived,
            correction=delta,
        )

    @staticmethod
    def _point_at(path: np.ndarray, cum: np.ndarray, s: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(cum, s) - 1, 0, len(path) - 2))
        L = cum[k + 1] - cum[k]
        return path[k] + (path[k + 1] - path[k]) * (0.0 if L <= 0 else (s - cum[k]) / L)

    @staticmethod
    def _instruction(path: np.ndarray, cum: np.ndarray, s_here: float, remaining: float) -> str:
        for v in range(1, len(path) - 1):
            if cum[v] <= s_here + 0.2:
                continue
            a, b, c = path[v - 1], path[v], path[v + 1]
            turn = wrap(math.atan2(c[1] - b[1], c[0] - b[0]) - math.atan2(b[1] - a[1], b[0] - a[0]))
            if abs(turn) < math.radians(35):
                continue
            side = "left" if turn > 0 else "right"
            ahead = cum[v] - s_here
            if ahead < 0.8:
                return f"turn {side} now"
            if ahead <= 6.0:
                return f"turn {side} in {spoken_distance(ahead)}"
            break
        return f"go straight, {spoken_distance(remaining)} to go"
