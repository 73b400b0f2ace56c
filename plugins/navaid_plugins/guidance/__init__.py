"""Scene plugin ``guidance``: which way should the user go?

Heading sources, tried in the configured ``priority`` order; the first that has an answer gives the
*preferred* heading:

1. ``floorplan``: wayfinding to a named destination on a floorplan (:mod:`.wayfinding`, CRC
   paper §VII): shortest path, progress from the odometry (``world_from_camera``), drift reset by
   matching the detected ``walls`` to the floorplan, arrival;
2. ``waypoint``: a recognised object of the ``target`` class (``doorway``, ``stairway``) from
   ``objects`` or ``waypoints``;
3. ``manhattan``: the Manhattan axis the user walks along, with hysteresis (helmet paper §4, §5.2).

Then, when ``free_space`` or ``obstacles`` are present, the heading nearest the preferred one that
leaves a clear corridor of the user's width for the look-ahead distance, inside the free-space
polygon where it observes the floor and clear of the obstacles seen now or in the last
``obstacle_memory_s`` (:func:`.heading.corridor_heading`, :mod:`.obstacle_memory`), becomes the
final heading (source ``free-space`` when it had
to deviate). Headings are in the absolute frame (rad, 0 = +x, counter-clockwise) as
:class:`.frame_guard.AbsoluteFrameGuard` keeps it: when the upstream orientation jumps by more
than ``max_frame_jump_deg`` relative to the odometry, the last accepted frame is held and the
pose, free space, walls and waypoints are mapped into it.
Provides ``guidance`` (navaid.state.Guidance) with an instruction for the speech output.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
from pydantic import Field

from navaid import Guidance, PluginConfig, PluginError, Scene, hookimpl

from .floorplan import FloorplanError, load_floorplan
from .frame_guard import AbsoluteFrameGuard
from .heading import ManhattanHeading, View, corridor_heading, wrap
from .inside import load_kernels
from .obstacle_memory import ObstacleMemory
from .wayfinding import Navigator, spoken_distance

__all__ = ["GuidancePlugin"]

Source = Literal["floorplan", "waypoint", "manhattan"]


class GuidanceConfig(PluginConfig):
    priority: list[Source] = Field(
        ["floorplan", "waypoint", "manhattan"],
        min_length=1,
        description="heading sources in order of preference: floorplan, waypoint, manhattan (the first with an answer wins)",
    )
    free_space: bool = Field(True, description="steer around obstacles inside the free-space polygon when it is provided")
    floorplan: str | None = Field(None, description="floorplan file (YAML or GeoJSON: walls, destinations, start); path relative to the working directory")
    destination: str | None = Field(None, description="named destination on the floorplan")
    start: tuple[float, float, float] | None = Field(
        None, description="start pose on the floorplan: x (m), y (m), heading (deg, 0 = +x, CCW); default: the floorplan's start"
    )
    target: Literal["doorway", "stairway"] | None = Field(None, description="guide to the nearest recognised object of this class (waypoint source)")
    user_width_m: float = Field(0.6, gt=0.1, le=2.0, description="width of the clear corridor the user needs (m, 0.1-2)")
    look_ahead_m: float = Field(2.0, gt=0.3, le=10.0, description="length of the clear corridor checked ahead (m, 0.3-10)")
    view_near_m: float = Field(1.0, ge=0, le=5, description="the free-space polygon observes the floor from this far ahead (closer floor is below the image) (m, 0-5)")
    view_range_m: float = Field(4.0, gt=0.5, le=20, description="... up to this far (the depth range) (m, 0.5-20)")
    obstacle_memory_s: float = Field(10.0, ge=0, le=120, description="obstacles out of view are steered around for this long after they were last seen (s, 0-120)")
    max_deviation_deg: float = Field(60.0, ge=0, le=90, description="deviation from the preferred heading searched first around obstacles; beyond it only when nothing within it is clear (deg, 0-90)")
    hysteresis_deg: float = Field(20.0, ge=0, le=40, description="Manhattan heading: the walking direction must come within 45 - this of another axis (deg, 0-40)")
    confirm_s: float = Field(0.5, ge=0, le=5, description="Manhattan heading: ... for this long before the axis changes (s, 0-5)")
    clearance_m: float = Field(0.45, ge=0.1, le=2.0, description="floorplan paths keep this distance from walls (m, 0.1-2)")
    path_look_ahead_m: float = Field(1.0, gt=0.1, le=5.0, description="floorplan: steer towards the path point this far ahead (m)")
    arrive_radius_m: float = Field(0.3, gt=0.05, le=3.0, description="floorplan: the destination is reached within this distance (m)")
    wall_matching: bool = Field(True, description="floorplan: reset odometry drift by matching detected walls to the floorplan's walls")
    wall_gain: float = Field(0.3, gt=0, le=1, description="floorplan: share of a wall-matching offset corrected per frame (0-1]")
    match_distance_m: float = Field(0.4, gt=0, le=3, description="floorplan: largest offset between a detected wall and its floorplan face that is matched (m, 0-3)")
    min_wall_extent_m: float = Field(1.0, ge=0, le=10, description="floorplan: detected walls shorter than this are not matched (furniture, boxes) (m, 0-10)")
    max_frame_jump_deg: float = Field(10.0, gt=0, le=180, description="hold the absolute frame when the upstream orientation (world_from_camera · pose⁻¹) jumps by more than this (deg, 0-180)")


class GuidancePlugin(Scene):
    """Desired heading, waypoint, remaining distance and spoken instruction (floorplan, recognised
    waypoints, Manhattan axis; around obstacles through the free space)."""

    name = "guidance"
    Config = GuidanceConfig
    needs = ("world_from_camera",)
    uses = ("pose", "free_space", "obstacles", "objects", "waypoints", "walls")
    provides = ("guidance",)

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        c = self.config
        self.plan = None
        if c.floorplan is not None:
            if c.destination is None:
                raise PluginError("guidance: a floorplan needs a `destination`")
            try:
                self.plan = load_floorplan(c.floorplan)
            except FloorplanError as exc:
                raise PluginError(str(exc)) from None
            if c.destination not in self.plan.destinations:
                raise PluginError(f"guidance: destination {c.destination!r} is not in {c.floorplan} (it has: {', '.join(sorted(self.plan.destinations))})")

    def open(self) -> None:
        c = self.config
        load_kernels()
        self.manhattan = ManhattanHeading(c.hysteresis_deg, c.confirm_s)
        self.guard = AbsoluteFrameGuard(c.max_frame_jump_deg)
        self.memory = ObstacleMemory(c.obstacle_memory_s)
        self.navigator = None
        if self.plan is not None:
            start = None
            if c.start is not None:
                start = np.array([c.start[0], c.start[1], math.radians(c.start[2])])
            self.navigator = Navigator(
                self.plan, c.destination, clearance_m=c.clearance_m, look_ahead_m=c.path_look_ahead_m,
                arrive_radius_m=c.arrive_radius_m, gain=c.wall_gain, match_distance_m=c.match_distance_m,
                min_wall_extent_m=c.min_wall_extent_m,
                wall_matching=c.wall_matching, start=start,
            )
        self.sources: dict[str, int] = {}
        self._last: Guidance | None = None

    def _waypoint(self, state, T: np.ndarray, C: np.ndarray, position: np.ndarray):
        target = self.config.target
        if target is None:
            return None
        candidates = []
        for obj in state.objects or []:
            if obj.label == target:
                p = (T @ np.append(np.asarray(obj.position_camera, float), 1.0))[:2]
                candidates.append(p)
        for wp in state.waypoints or []:
            if wp.kind == target:
                candidates.append(C[:2, :2] @ np.asarray(wp.position_abs, float)[:2] + C[:2, 3])
        if not candidates:
            return None
        p = min(candidates, key=lambda q: float(np.linalg.norm(q - position)))
        d = float(np.linalg.norm(p - position))
        return math.atan2(p[1] - position[1], p[0] - position[0]), p, d

    def process(self, state):
        c = self.config
        if state.world_from_camera is None:
            # the orientation was lost for this frame: repeat the last guidance, marked unsure
            if self._last is None:
                return None
            return {"guidance": dataclasses.replace(self._last, confidence=0.0)}
        C = self.guard.correction(state.world_from_camera, state.pose)
        T = C @ np.asarray(state.world_from_camera, float)
        walls, free_space = state.walls, None if state.free_space is None else np.asarray(state.free_space.polygon_abs, float)
        if not np.allclose(C, np.eye(4)):
            walls = [dataclasses.replace(w, plane_abs=np.linalg.inv(C).T @ np.asarray(w.plane_abs, float)) for w in walls or []]
            if free_space is not None:
                free_space = free_space @ C[:2, :2].T + C[:2, 3]
        position = T[:2, 3]
        forward = T[:2, 2]
        facing = math.atan2(forward[1], forward[0])
        intr = state.frame.intrinsics
        view = View(position, facing, math.atan((intr.width - 0.5 - intr.cx) / intr.fx), math.atan((intr.cx + 0.5) / intr.fx),
                    c.view_near_m, c.view_range_m)
        seen = None if state.obstacles is None else [
            np.asarray(o.footprint_abs, float)[:, :2] @ C[:2, :2].T + C[:2, 3] for o in state.obstacles
        ]
        footprints = self.memory.update(state.timestamp, seen, view)
        axis = self.manhattan.update(state.timestamp, position, forward)
        heading = None
        source = ""
        waypoint = None
        remaining = None
        instruction = ""
        arrived = False
        confidence = 1.0
        for name in c.priority:
            if name == "floorplan" and self.navigator is not None:
                if self.navigator.phi is None:
                    self.navigator.align(position, facing)
                step = self.navigator.step(position, walls, footprints)
                heading, waypoint, remaining = step.heading, step.destination_abs, step.remaining_m
                instruction, arrived = step.instruction, step.arrived
            elif name == "waypoint":
                found = self._waypoint(state, T, C, position)
                if found is not None:
                    heading, waypoint, remaining = found
                    instruction = f"{c.target} ahead, {spoken_distance(remaining)}"
            elif name == "manhattan":
                heading = axis
            if heading is not None:
                source = name
                break
        if heading is None:
            heading, source, confidence = facing, "none", 0.0
        if c.free_space and (free_space is not None or footprints) and not arrived:
            limit = c.look_ahead_m if remaining is None else max(0.6, min(c.look_ahead_m, remaining))
            adjusted, clear = corridor_heading(
                free_space, position, heading, c.user_width_m, limit, c.max_deviation_deg, footprints=footprints, view=view
            )
            if abs(wrap(adjusted - heading)) > 1e-6:
                side = "left" if wrap(adjusted - heading) > 0 else "right"
                if not instruction.startswith("turn") or clear < limit:
                    instruction = f"obstacle ahead, bear {side}"
                heading, source = adjusted, "free-space"
            confidence = min(confidence, clear / limit if limit > 0 else 1.0)
        self.sources[source] = self.sources.get(source, 0) + 1
        self._last = Guidance(
                heading=float(wrap(heading)),
                source=source,
                confidence=float(np.clip(confidence, 0.0, 1.0)),
                waypoint=None if waypoint is None else np.asarray(waypoint, float),
                remaining_m=None if remaining is None else float(remaining),
                instruction=instruction,
                arrived=bool(arrived),
            )
        return {"guidance": self._last}

    def finish(self) -> dict:
        out = {"sources": self.sources, "manhattan_changes": self.manhattan.changes, "frame_held_frames": self.guard.held_frames}
        if self.navigator is not None:
            out["wall_corrections"] = self.navigator.corrections
            out["replans"] = self.navigator.replans
            out["arrived"] = self.navigator.arrived
            if self.navigator.position_plan is not None:
                out["position_plan"] = [float(v) for v in self.navigator.position_plan]
        return out


@hookimpl
def navaid_register_plugins(register):
    register(GuidancePlugin)
