"""Guidance: floorplans and paths, Manhattan heading with hysteresis, free-space corridors, wall
matching and the plugin's instructions. The closed loop in simulation is measured by
benchmarks/guidance.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navaid import FreeSpace, Guidance, WallPlane
from navaid_plugins.guidance.floorplan import FloorplanError, load_floorplan, plan_path
from navaid_plugins.guidance.heading import ManhattanHeading, corridor_heading
from navaid_plugins.guidance.wayfinding import Navigator, spoken_distance

ROOM = """
walls:
  - [[0, 0], [10, 0]]
  - [[10, 0], [10, 6]]
  - [[10, 6], [0, 6]]
  - [[0, 6], [0, 0]]
  - [[5, 0], [5, 4]]      # a partition: the way round is through the gap at y 4..6
destinations: {east: [8, 1], north: [2, 5]}
start: [2, 1, 0.0]
"""


@pytest.fixture
def room(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text(ROOM)
    return load_floorplan(path)


def test_path_goes_round_the_partition_with_clearance(room):
    grid = room.grid(clearance_m=0.45)
    path = plan_path(grid, np.array([2.0, 1.0]), room.destinations["east"])
    assert np.allclose(path[0], [2, 1]) and np.allclose(path[-1], [8, 1])
    assert path[:, 1].max() > 4.4  # it must pass the gap above the partition's end
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(path[:-1], path[1:])])
    from navaid.geometry import point_segment_distance

    clearance = np.min([point_segment_distance(dense[1:-1], w[0], w[1]).min() for w in room.walls])
    assert clearance >= 0.45 - 0.1  # grid resolution
    assert len(path) <= 6  # shortened to its corners


def test_geojson_floorplan_and_errors(tmp_path):
    geo = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]}, "properties": {}},
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [3, 2]}, "properties": {"name": "door"}},
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 1]}, "properties": {"name": "start", "yaw": 0.5}},
        ],
    }
    path = tmp_path / "plan.geojson"
    path.write_text(json.dumps(geo))
    plan = load_floorplan(path)
    assert plan.walls.shape == (4, 2, 2) and np.allclose(plan.destinations["door"], [3, 2]) and plan.start[2] == 0.5
    bad = tmp_path / "bad.yaml"
    bad.write_text("walls: nope\n")
    with pytest.raises(FloorplanError, match="bad.yaml"):
        load_floorplan(bad)


def test_manhattan_heading_changes_once_per_turn():
    heading = ManhattanHeading(hysteresis_deg=20, confirm_s=0.5)
    rng = np.random.default_rng(0)
    t, p, yaw = 0.0, np.zeros(2), 0.1
    axes = []
    # straight east with a swaying gait, a 90° left turn, straight north, a right turn back east
    for segment_yaw, seconds in [(0.1, 6), (math.pi / 2 - 0.1, 6), (0.05, 6)]:
        for _ in range(int(seconds * 30)):
            yaw += np.clip(segment_yaw - yaw, -math.radians(90) / 30, math.radians(90) / 30)
            sway = math.radians(25) * math.sin(2 * math.pi * t)  # the head looks around
            p = p + 1.0 / 30 * np.array([math.cos(yaw), math.sin(yaw)]) + rng.normal(0, 0.005, 2)
            axes.append(heading.update(t, p, np.array([math.cos(yaw + sway), math.sin(yaw + sway)])))
            t += 1 / 30
    changes = sum(1 for a, b in zip(axes, axes[1:]) if a != b)
    assert changes == 2 == heading.changes
    assert axes[0] == 0.0 and axes[len(axes) // 2] == pytest.approx(math.pi / 2) and axes[-1] == 0.0


def test_corridor_heading_goes_round_an_obstacle():
    # free space: a 4 m wide band ahead with a box-shaped notch blocking straight ahead
    polygon = np.array([[0, -2], [1.0, -2], [1.0, 0.3], [1.6, 0.3], [1.6, -2], [5, -2], [5, 2], [0, 2]], float)
    heading, clear = corridor_heading(polygon, np.array([0.0, 0.0]), 0.0, width_m=0.6, look_ahead_m=2.0)
    assert clear == 2.0
    assert math.degrees(heading) > 10  # to the left of the notch
    straight, _ = corridor_heading(np.array([[0, -2], [5, -2], [5, 2], [0, 2]], float), np.zeros(2), 0.0)
    assert straight == 0.0


def test_wall_matching_removes_an_offset(room):
    nav = Navigator(room, "east", gain=1.0)
    nav.align(np.zeros(2), 0.0)  # abs origin = start (2, 1), facing +x
    # the odometry believes the user is 0.3 m further north than the truth; the south wall (y = 0
    # in the plan) is seen 1.0 m to the right of the true position: in abs y = -1.0 + 0.3
    believed = np.array([1.0, 0.3])
    wall = WallPlane(plane_abs=np.array([0.0, 1.0, 0.0, 1.0 - 0.3]), extent_m=3.0)
    step = nav.step(believed, [wall])
    assert step.correction[1] == pytest.approx(-0.3, abs=1e-6)
    assert nav.to_plan(believed)[1] == pytest.approx(1.0, abs=1e-6)


def test_navigator_instructions_and_arrival(room):
    nav = Navigator(room, "north")
    nav.align(np.zeros(2), 0.0)
    first = nav.step(np.zeros(2))
    assert first.instruction.startswith(("turn left", "go straight")) and first.remaining_m > 3
    last = nav.step(np.array([0.0, 4.0]))  # abs (0, 4) = plan (2, 5)
    assert last.arrived and last.instruction == "destination reached"
    assert spoken_distance(2.2) == "two metres" and spoken_distance(0.7) == "one metre"


def test_plugin_in_a_pipeline_without_floorplan(navaid_registry):
    from navaid.state import Frame, Intrinsics, State

    cls = navaid_registry.get("guidance", "scene")
    plugin = cls(cls.Config(priority=["manhattan"]))
    plugin.open()
    state = State(Frame(index=0, timestamp=0.0, intrinsics=Intrinsics(4, 3, 2.0, 2.0, 2.0, 1.5)))
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)  # camera looking along +x
    state.world_from_camera = T
    state.free_space = FreeSpace(polygon_abs=np.array([[0, -2], [5, -2], [5, 2], [0, 2]], float), polygon_camera=np.zeros((4, 3)))
    g = plugin.process(state)["guidance"]
    assert isinstance(g, Guidance) and g.source == "manhattan" and g.heading == 0.0
