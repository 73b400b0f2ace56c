"""Guidance: floorplans and paths, Manhattan heading with hysteresis, free-space corridors and the
obstacle memory, obstacle replanning, wall matching, the frame guard and the plugin's
instructions. One closed loop in simulation is test_closed_loop.py; the bar (10 seeds per scene,
drift) is benchmarks/guidance.py."""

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


THICK = """
walls:
  - [[0, 0], [10, 0]]
  - [[10, 0], [10, 6]]
  - [[10, 6], [0, 6]]
  - [[0, 6], [0, 0]]
  # a 0.12 m thick partition across x 3..7 at y 3.00..3.12: two faces and two end caps
  - [[3, 3.0], [7, 3.0]]
  - [[7, 3.0], [7, 3.12]]
  - [[7, 3.12], [3, 3.12]]
  - [[3, 3.12], [3, 3.0]]
destinations: {east: [8, 1]}
start: [5, 2, 0.0]
"""


@pytest.fixture
def thick(tmp_path):
    path = tmp_path / "thick.yaml"
    path.write_text(THICK)
    return load_floorplan(path)


def test_wall_matching_uses_the_visible_face_of_a_thick_wall(thick):
    nav = Navigator(thick, "east", gain=1.0)
    nav.align(np.zeros(2), 0.0)  # abs origin = plan (5, 2)
    # the estimate is 0.08 m north of the truth (plan y 2.0): the partition's near face (plan
    # y 3.0, 1.0 m north of the truth) is seen at plan y 3.08; the far face (y 3.12) is nearer
    # in offset (0.04 m) but hidden behind the near one. The plane faces the user: normal −y.
    believed = np.array([0.0, 0.08])
    seen = WallPlane(plane_abs=np.array([0.0, -1.0, 0.0, 0.08 + 1.0]), extent_m=3.0)
    step = nav.step(believed, [seen])
    assert step.correction[1] == pytest.approx(-0.08, abs=1e-6)
    assert nav.to_plan(believed)[1] == pytest.approx(2.0, abs=1e-6)


def test_wall_matching_ignores_short_and_distant_planes(room):
    nav = Navigator(room, "east", gain=1.0)
    nav.align(np.zeros(2), 0.0)
    believed = np.array([1.0, 0.3])
    furniture = WallPlane(plane_abs=np.array([0.0, 1.0, 0.0, 1.0 - 0.3]), extent_m=0.6)  # a box side
    far_off = WallPlane(plane_abs=np.array([0.0, 1.0, 0.0, 0.2]), extent_m=3.0)  # 0.5 m from the wall
    assert not np.any(nav.step(believed, [furniture]).correction)
    assert not np.any(nav.step(believed, [far_off]).correction)


def test_obstacle_memory_keeps_what_left_the_view_and_forgets_what_is_seen_gone():
    from navaid_plugins.guidance.heading import View
    from navaid_plugins.guidance.obstacle_memory import ObstacleMemory

    box = np.array([[2.0, -0.5], [2.6, -0.5], [2.6, 0.5], [2.0, 0.5]])
    memory = ObstacleMemory(memory_s=10.0)
    ahead = View(np.zeros(2), 0.0, math.radians(30), math.radians(30))
    assert len(memory.update(0.0, [box], ahead)) == 1
    # walked on to x = 2, facing +x: the box is beside the user, out of the view: remembered
    beside = View(np.array([2.3, 1.0]), 0.0, math.radians(30), math.radians(30))
    assert len(memory.update(2.0, [], beside)) == 1
    # a frame without obstacle measurements keeps the memory
    assert len(memory.update(2.1, None, ahead)) == 1
    # seen again where it was, and it is not there: forgotten
    assert memory.update(2.2, [], ahead) == []


def test_corridor_heading_avoids_a_remembered_obstacle_beside_the_user():
    from navaid_plugins.guidance.heading import View

    # the user at the origin facing +x turns left towards 60°; a box sits just left of the
    # origin, out of the camera's ±30° view (the free-space polygon knows nothing of it)
    view = View(np.zeros(2), 0.0, math.radians(30), math.radians(30), near_m=1.0, range_m=4.0)
    polygon = np.array([[0, 0], [4 * math.cos(0.52), -4 * math.sin(0.52)], [4 * math.cos(0.52), 4 * math.sin(0.52)]])
    box = np.array([[0.3, 0.5], [0.9, 0.5], [0.9, 1.2], [0.3, 1.2]])
    free, _ = corridor_heading(polygon, np.zeros(2), math.radians(60), look_ahead_m=2.0, view=view)
    assert free == pytest.approx(math.radians(60))  # unknown floor outside the view is not blocked
    steered, clear = corridor_heading(polygon, np.zeros(2), math.radians(60), look_ahead_m=2.0, footprints=[box], view=view)
    assert clear == 2.0 and abs(steered - math.radians(60)) > math.radians(10)
    from navaid.geometry import points_in_polygon
    from navaid_plugins.guidance.heading import _corridor_samples

    assert not points_in_polygon(_corridor_samples(np.zeros(2), steered, 0.6, 2.0, 0.2, 0.05).reshape(-1, 2), box).any()


def test_navigator_plans_round_an_obstacle_it_meets(room):
    nav = Navigator(room, "north")
    nav.align(np.zeros(2), 0.0)  # plan (2, 1); "north" is at plan (2, 5): straight up x = 2
    assert np.allclose(nav.path[:, 0], 2.0)
    table = np.array([[1.2, 2.5], [2.8, 2.5], [2.8, 3.2], [1.2, 3.2]])  # across the way, plan frame
    step = nav.step(np.zeros(2), None, [table - np.array([2.0, 1.0])])  # abs = plan − (2, 1)
    assert nav.replans == 1
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in zip(nav.path[:-1], nav.path[1:])])
    from navaid_plugins.guidance.floorplan import near_polygons

    assert not near_polygons(dense, [table], 0.4).any()
    assert abs(step.heading - math.pi / 2) > math.radians(5)  # it no longer heads straight at the table


def test_frame_guard_dead_reckons_and_holds_the_frame_across_a_jump():
    from navaid_plugins.guidance.frame_guard import AbsoluteFrameGuard

    def rz(deg):
        T = np.eye(4)
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        T[:2, :2] = [[c, -s], [s, c]]
        return T

    guard = AbsoluteFrameGuard(max_jump_deg=10.0)
    guarded = []
    for k in range(20):
        P = np.eye(4)
        P[0, 3] = 8.0 + 0.1 * k  # walking along the odometry's x, 8 m from its origin
        A = rz(2.0) if 5 <= k < 10 else rz(35.0) if k >= 10 else np.eye(4)  # a re-estimate, then a jump
        W = A @ P
        guarded.append(guard.correction(W, P) @ W)
    steps = [np.linalg.norm(b[:2, 3] - a[:2, 3]) for a, b in zip(guarded, guarded[1:])]
    assert max(steps) == pytest.approx(0.1, abs=1e-9)  # upstream jumps by 0.28 m at k = 5 and 4.7 m at k = 10
    assert guard.held_frames == 10
    yaw = math.degrees(math.atan2(guarded[-1][1, 0], guarded[-1][0, 0]))
    assert yaw == pytest.approx(2.0)  # the 35° jump is not accepted
