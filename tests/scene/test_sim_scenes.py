"""manhattan-floor + free-space on the ``sim`` sensor's built-in scenes, against its ground truth.

The free space is scored as the benchmark's "sensed" variant: the polygon stops where the floor
is deeper than the sensor's 4.5 m depth range (``sensed_depth_m``) and so does the truth (the
sim's ``free_space_sensed_abs``; the contract's truth reaches 10 m, beyond what a 4.5 m depth
camera can know; see benchmarks/free_space.py, which reports both). Each scene: the first 12 frames of its straight
walk, manhattan-floor without a pose (every frame estimated from the frame itself).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely.geometry as sg

from navaid import State
from navaid.metrics.polygon import (
    manhattan_error_deg,
    plane_normal_error_deg,
    polygon_camera_to_world,
    polygon_iou,
    unsafe_area,
)

sim = pytest.importorskip("navaid_plugins.sim", reason="the sim sensor")

from navaid_plugins.free_space import FreeSpacePlugin  # noqa: E402
from navaid_plugins.manhattan_floor import ManhattanFloor  # noqa: E402

RANGE_M = 4.5
SCENES = ["corridor", "office", "doorway", "wall-ahead", "stairs-up", "stairs-down", "cluttered"]


def _score(scene: str, seed: int, frames: int = 12) -> dict[str, list[float]]:
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=seed, trajectory="straight", frames=frames))
    sensor.open()
    plugins = [ManhattanFloor(), FreeSpacePlugin(FreeSpacePlugin.Config(sensed_depth_m=RANGE_M))]
    out: dict[str, list[float]] = {"iou": [], "unsafe": [], "floor": [], "manhattan": []}
    try:
        while (frame := sensor.read()) is not None:
            state = State(frame)
            for p in plugins:
                for k, v in (p.process(state) or {}).items():
                    state.set(k, v)
            truth = frame.truth
            T = truth["world_from_camera"]
            assert state.floor is not None and state.free_space is not None
            true_xy = np.asarray(truth["free_space_sensed_abs"])
            poly = polygon_camera_to_world(state.free_space.polygon_camera, T)
            out["iou"].append(polygon_iou(poly, true_xy, 2000))
            out["unsafe"].append(unsafe_area(poly, true_xy, 2000)[1])
            out["floor"].append(plane_normal_error_deg(state.floor.plane_camera, truth["floor_plane_camera"]))
            out["manhattan"].append(manhattan_error_deg(state.world_from_camera, T))
    finally:
        sensor.close()
    return out


# seed 0 of every scene, and variants that missed the Manhattan bar before the plane-based estimate
VARIANTS = [("office", 3), ("doorway", 5), ("stairs-down", 1), ("office", 2), ("wall-ahead", 2), ("stairs-up", 3)]
# and variants whose first frames see only the floor in depth, the yaw left to the lines: on
# wall-ahead 11 the wall's foot is as bright as the floor (found in colour only); on stairs-down
# 14 the structural lines are few and LSD broke them into pieces (34° and 2.6° off before)
VARIANTS += [("wall-ahead", 11), ("stairs-down", 14)]


@pytest.mark.slow
@pytest.mark.parametrize("scene,seed", [(s, 0) for s in SCENES] + VARIANTS)
def test_sim_scene_bars(scene, seed):
    r = _score(scene, seed)
    assert np.median(r["iou"]) >= 0.90, r["iou"]
    assert max(r["unsafe"]) <= 0.01, r["unsafe"]
    assert max(r["floor"]) <= 2.0, r["floor"]
    assert max(r["manhattan"]) <= 2.0, r["manhattan"]


@pytest.mark.slow
@pytest.mark.parametrize("scene,seed", [("stairs-down", 4), ("stairs-down", 5)])
def test_stair_drop_edge_closes_the_polygon_over_whole_walks(scene, seed):
    """The whole 60-frame straight walk of the stairs-down variants whose last frames (the drop
    edge 2.5–3 m ahead) let the polygon slip over the stairwell: the grid point of a pixel cell
    whose centre had no depth hid the step noses the rest of the cell saw, so no drop edge was
    found in those columns. Every frame's unsafe fraction within the bar."""
    r = _score(scene, seed, frames=60)
    assert len(r["unsafe"]) == 60
    assert max(r["unsafe"]) <= 0.01, np.round(r["unsafe"], 3).tolist()
    assert np.median(r["iou"]) >= 0.90, r["iou"]


@pytest.mark.slow
@pytest.mark.parametrize("scene,seed", [("doorway", 5), ("wall-ahead", 0), ("stairs-up", 3), ("stairs-down", 1), ("office", 2), ("cluttered", 2)])
def test_manhattan_and_floor_over_whole_walks(scene, seed):
    """manhattan-floor alone, without a pose, over the whole 60-frame straight walk of the variants
    whose worst frames missed 2° before the plane-based estimate: every frame within 2° (the
    bar is on the p99) for the Manhattan rotation and the floor normal."""
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=seed, trajectory="straight", frames=60))
    sensor.open()
    plugin = ManhattanFloor()
    manhattan, floor = [], []
    try:
        while (frame := sensor.read()) is not None:
            state = State(frame)
            for k, v in (plugin.process(state) or {}).items():
                state.set(k, v)
            assert state.floor is not None
            manhattan.append(manhattan_error_deg(state.world_from_camera, frame.truth["world_from_camera"]))
            floor.append(plane_normal_error_deg(state.floor.plane_camera, frame.truth["floor_plane_camera"]))
    finally:
        sensor.close()
    assert len(manhattan) == 60
    assert max(manhattan) <= 2.0, np.round(manhattan, 2).tolist()
    assert max(floor) <= 2.0, np.round(floor, 2).tolist()


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["corridor", "office"])
def test_yaw_from_lines_when_walls_give_no_depth(scene):
    """With the depth of everything but the floor removed (as glass walls would), no plane
    constrains the yaw: the LSD lines' vanishing points must give it (every frame within 2°)."""
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=0, trajectory="straight", frames=20))
    sensor.open()
    plugin = ManhattanFloor()
    errors = []
    try:
        while (frame := sensor.read()) is not None:
            ground = [i for i, name in frame.truth["label_names"].items() if name == "ground"]
            frame.depth = np.where(np.isin(frame.truth["labels"], ground), frame.depth, 0.0).astype(np.float32)
            state = State(frame)
            for k, v in (plugin.process(state) or {}).items():
                state.set(k, v)
            errors.append(manhattan_error_deg(state.world_from_camera, frame.truth["world_from_camera"]))
    finally:
        sensor.close()
    assert plugin.stats["line_estimates"] == 20  # the planes alone left the yaw free in every frame
    assert max(errors) <= 2.0, np.round(errors, 2).tolist()


def test_state_jsonl_fields(navaid_run, tmp_path):
    """A profile run writes the issue's state.jsonl shapes for floor, free_space and obstacles."""
    profile = {
        "name": "scene-test",
        "sensor": {"plugin": "sim", "scene": "office", "frames": 3},
        "scene": [{"plugin": "manhattan-floor"}, {"plugin": "free-space"}],
    }
    result = navaid_run(profile, out_dir=tmp_path / "run")
    assert result.exit_code == 0 and result.frames == 3
    assert not result.report.get("errors"), result.report.get("errors")
    records = [json.loads(line) for line in (tmp_path / "run" / "state.jsonl").read_text().splitlines()]
    assert len(records) == 3
    rec = records[-1]
    floor = rec["floor"]
    a, b, c, d = floor["plane_camera"]
    assert abs(np.linalg.norm([a, b, c]) - 1) < 1e-6 and 1.0 < d < 2.2 and 0 < floor["inlier_ratio"] <= 1
    fs = rec["free_space"]
    assert len(fs["polygon_abs"]) >= 3 and all(len(p) == 2 for p in fs["polygon_abs"])
    assert len(fs["polygon_camera"]) == len(fs["polygon_abs"]) and all(len(p) == 3 for p in fs["polygon_camera"])
    for o in rec["obstacles"]:
        assert {"centroid_camera", "footprint_abs", "height", "distance", "bearing"} <= set(o)
    T = np.asarray(rec["world_from_camera"])
    assert T.shape == (4, 4)


@pytest.mark.parametrize("plugin", ["manhattan-floor", "free-space"])
def test_conformance(plugin, navaid_conformance):
    """navaid's conformance suite: documented config, known fields, declared outputs only,
    idempotent close, deterministic offline runs."""
    profile = {
        "name": "conformance",
        "sensor": {"plugin": "sim", "scene": "corridor", "frames": 4},
        "scene": [{"plugin": "manhattan-floor"}, {"plugin": "free-space"}],
    }
    navaid_conformance(plugin, profile)


def _sensed_scores(scene: str, seed: int, trajectory: str, frames: int, first: int, posed: bool) -> tuple[list[float], list[float]]:
    """manhattan-floor + free-space (the polygon cut at the 4.5 m depth range) on the first ``frames``
    frames of a 60-frame walk, with the sim's true motion as the ``pose`` when ``posed`` (else
    the frames before ``first`` are skipped): (IoU, unsafe fraction) against the sensed truth of
    the frames from ``first`` on."""
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=seed, trajectory=trajectory, frames=60))
    sensor.open()
    plugins = [ManhattanFloor(), FreeSpacePlugin(FreeSpacePlugin.Config(sensed_depth_m=RANGE_M))]
    iou, unsafe = [], []
    T0 = None
    try:
        for i in range(frames):
            frame = sensor.read()
            T0 = frame.truth["world_from_camera"] if T0 is None else T0
            if i < first and not posed:
                continue
            state = State(frame)
            if posed:
                state.set("pose", np.linalg.inv(T0) @ frame.truth["world_from_camera"])
            for p in plugins:
                for k, v in (p.process(state) or {}).items():
                    state.set(k, v)
            if i < first:
                continue
            truth = frame.truth
            poly = polygon_camera_to_world(state.free_space.polygon_camera, truth["world_from_camera"])
            true_xy = np.asarray(truth["free_space_sensed_abs"])
            iou.append(polygon_iou(poly, true_xy, 2000))
            unsafe.append(unsafe_area(poly, true_xy, 2000)[1])
    finally:
        sensor.close()
    return iou, unsafe


@pytest.mark.slow
@pytest.mark.parametrize("seed,posed,first", [(0, False, 44), (1, False, 44), (14, True, 44), (0, True, 30)])
def test_stairs_down_edge_is_not_free(seed, posed, first):
    """Walking up to a stairway going down (the 60-frame straight walk from frame ``first`` on:
    from 44, the edge 3.5–4.2 m ahead, its steps beyond the 4.5 m depth range or hidden behind
    the edge): the free-space polygon stops at the floor's edge (unsafe ≤ 1 % of it in every
    frame). Seed 0 from frame 30: the room's wall pieces beside the stairwell are not ended at
    its opening, whose far side has no depth, since no floor passes under it. Seed 14,
    with the true motion as the pose: in its last frame the floor's edge is 4.26 m deep and the
    floor beyond it would have been 4.41 m deep, within the 0.1 m margin below the sensing limit
    in which floor may be lost to noise; its pixel cells, though, are wholly empty, which noise
    never does (4.6 % unsafe before)."""
    iou, unsafe = _sensed_scores("stairs-down", seed, "straight", 60, first, posed)
    assert len(unsafe) == 60 - first
    assert max(unsafe) <= 0.01, unsafe
    assert np.median(iou) >= 0.90, iou


@pytest.mark.slow
def test_a_doorway_whose_far_side_is_out_of_range_stays_open():
    """Looking around doorway 2 from 3.3–4 m, the far room behind the wall's doorways is beyond
    the 4.5 m depth range: no depth there, where the wall, had it continued, would have been
    measured. The wall's pieces end at the doorways (they were extended across them: IoU 0.82
    in these frames); every frame's polygon IoU ≥ 0.85 and unsafe ≤ 1 %, without a pose."""
    iou, unsafe = _sensed_scores("doorway", 2, "look-around", 28, 13, posed=False)
    assert len(iou) == 15
    assert min(iou) >= 0.85, np.round(iou, 3).tolist()
    assert max(unsafe) <= 0.01, unsafe



@pytest.mark.slow
def test_turned_obstacles_get_turned_footprints():
    """Cluttered seed 2, looking around (frame 40 of 60), one frame without a pose: a box turned
    31° and a chair turned 5° (Euclidean clusters) get minimum-area rectangles. Each footprint
    holds ≥ 95 % of the true one and fits it (IoU; the axis-aligned boxes gave 0.38 and 0.64)."""
    sensor = sim.SimSensor(sim.SimConfig(scene="cluttered", seed=2, trajectory="look-around", frames=60))
    sensor.open()
    try:
        for _ in range(41):
            frame = sensor.read()
    finally:
        sensor.close()
    state = State(frame)
    for plugin in (ManhattanFloor(), FreeSpacePlugin(FreeSpacePlugin.Config(sensed_depth_m=RANGE_M))):
        plugin.open()
        for k, v in plugin.process(state).items():
            state.set(k, v)
    world_from_abs = frame.truth["world_from_camera"] @ np.linalg.inv(state.world_from_camera)
    predicted = [sg.Polygon(np.asarray(o.footprint_abs)[:, :2] @ world_from_abs[:2, :2].T + world_from_abs[:2, 3])
                 for o in state.obstacles]
    fits = {}
    for o in frame.truth["obstacles"]:
        truth = sg.Polygon(o["footprint_abs"])
        edge = o["footprint_abs"][1] - o["footprint_abs"][0]
        turned = np.degrees(np.arctan2(edge[1], edge[0])) % 90.0
        turned = min(turned, 90.0 - turned)
        for p in predicted:
            if turned > 3.0 and p.intersection(truth).area > 0.5 * truth.area:
                assert p.intersection(truth).area >= 0.95 * truth.area
                fits[(o["label"], round(turned))] = p.intersection(truth).area / p.union(truth).area
    assert fits[("parallelepiped", 31)] >= 0.6 and fits[("chair", 5)] >= 0.7, fits


def _walk_with_true_motion(scene: str, seed: int, trajectory: str = "straight", frames: int | None = None):
    """(frame, T_world_camera, pose) along the sim walk (whole unless ``frames``), the pose the
    sim's true motion since the first frame (what a perfect odometry would report)."""
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=seed, trajectory=trajectory, frames=frames))
    sensor.open()
    T0 = None
    try:
        while (frame := sensor.read()) is not None:
            T = frame.truth["world_from_camera"]
            T0 = T if T0 is None else T0
            yield frame, T, np.linalg.inv(T0) @ T
    finally:
        sensor.close()


def _manhattan_floor_with_true_motion(scene: str, seed: int, configs: list[dict], trajectory: str = "straight",
                                      frames: int | None = None) -> list[tuple[ManhattanFloor, list[float], list[float]]]:
    """One manhattan-floor per config on the same walk (whole unless ``frames``), given the sim's
    true motion as the odometry ``pose``: (plugin, floor-normal errors, Manhattan errors) in deg."""
    runs = [(ManhattanFloor(ManhattanFloor.Config(**config)), [], []) for config in configs]
    for frame, T, pose in _walk_with_true_motion(scene, seed, trajectory, frames):
        for plugin, floor, manhattan in runs:
            state = State(frame)
            state.set("pose", pose)
            out = plugin.process(state)
            floor.append(plane_normal_error_deg(out["floor"].plane_camera, frame.truth["floor_plane_camera"]))
            manhattan.append(manhattan_error_deg(out["world_from_camera"], T))
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("scene,seed,ungated_deg", [("stairs-down", 0, 0.4), ("wall-ahead", 2, 0.3)])
def test_the_carried_orientation_survives_misleading_frames(scene, seed, ungated_deg):
    """With a pose, the walks' last frames mislead the frame's own fit: at the top of stairs-down
    0 the stairwell's treads and walls tilt its planes-only fit 3–4° for a few frames (the
    re-estimation with the colour image's lines is 0.56° off; with gray lines it was over 2°),
    walking up to wall-ahead 2's wall the one plane in view leaves its roll 0.4° off. Taking every re-estimation at once (the
    ungated scheme: drift_frames 1, a carried σ that grows at once, no σ gate) passes those errors to the
    floor and the Manhattan frame; the gated default keeps the carried orientation (every frame
    within 0.25°)."""
    (_, floor, manhattan), (_, floor_ungated, _) = _manhattan_floor_with_true_motion(
        scene, seed, [{}, {"drift_frames": 1, "drift_rate_deg": 1.0, "departure_sigmas": 1e6}])
    assert max(floor) <= 0.25 and max(manhattan) <= 0.25, (max(floor), max(manhattan))
    assert max(floor_ungated) > ungated_deg, max(floor_ungated)


@pytest.mark.slow
@pytest.mark.parametrize("seed,frames,ungated_deg", [(1, 150, 10.0), (2, 60, 4.0)])
def test_a_box_turned_off_the_axes_does_not_turn_the_carried_orientation(seed, frames, ungated_deg):
    """Looking around cluttered 1, the two faces of a box turned 26° off the room's axes fill the
    view for seconds: the frame's own fit is 26° off (with or without lines); in cluttered 2 a box
    turned 5.4° does so for more than drift_frames frames. With a pose that keeps tracking, a
    departure beyond max_departure_deg, or beyond departure_sigmas (3) standard deviations of the
    carried and the frame's orientations (0.1–0.2° each), is no drift and the carried orientation
    stays (every frame within 2°); let in, it leaves the Manhattan frame 26° (5.4°) off."""
    (gated, _, errors), (_, _, errors_ungated) = _manhattan_floor_with_true_motion(
        "cluttered", seed, [{}, {"max_departure_deg": 180.0, "departure_sigmas": 1e6}], trajectory="look-around", frames=frames)
    assert max(errors) <= 2.0, np.round(errors, 1).tolist()
    assert gated.stats["departures_not_drift"] > 0
    assert max(errors_ungated) > ungated_deg


def _turn_about_z(deg: float) -> np.ndarray:
    """The 4×4 rotation by ``deg`` degrees about z."""
    c, s = np.cos(np.deg2rad(deg)), np.sin(np.deg2rad(deg))
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _errors_after_an_odometry_jump(lost_at_jump: bool) -> list[float]:
    """Manhattan errors (deg) over corridor 0's first 30 frames when the odometry comes back from
    frame 10 on with its yaw 30° off, reporting the lost tracking at frame 10 or not."""
    from navaid import Tracking

    plugin = ManhattanFloor()
    jump = _turn_about_z(30.0)  # 30° about the odometry frame's z
    errors = []
    for frame, T, pose in _walk_with_true_motion("corridor", 0, frames=30):
        state = State(frame)
        state.set("pose", jump @ pose if frame.index >= 10 else pose)
        state.set("tracking", Tracking(ok=not (lost_at_jump and frame.index == 10), reason="residual"))
        errors.append(manhattan_error_deg(plugin.process(state)["world_from_camera"], T))
    return errors


@pytest.mark.slow
def test_a_lost_tracking_makes_the_orientation_re_estimated_at_once():
    """The odometry loses tracking at frame 10 and comes back with its yaw 30° off: the frame
    re-estimates the Manhattan frame from its own view (every frame within 2°). A jump the
    odometry does not report is carried (the gating trusts a tracking odometry)."""
    reported = _errors_after_an_odometry_jump(lost_at_jump=True)
    assert len(reported) == 30 and max(reported) <= 2.0, np.round(reported, 1).tolist()
    silent = _errors_after_an_odometry_jump(lost_at_jump=False)
    assert max(silent[:10]) <= 2.0 and min(silent[10:]) > 20.0, np.round(silent, 1).tolist()


def _errors_from_a_wrong_uncertain_start(sigma_deg: float) -> list[float]:
    """Manhattan errors (deg) over corridor 0's first 20 frames (the sim's true motion as the
    pose) when the first frame's orientation is left 20° off in yaw with a σ of ``sigma_deg``
    (what a first frame whose yaw nothing fixed leaves: no wall, only texture lines)."""
    plugin = ManhattanFloor()
    plugin.open()
    turn = _turn_about_z(20.0)
    errors = []
    for frame, T, pose in _walk_with_true_motion("corridor", 0, frames=20):
        state = State(frame)
        state.set("pose", pose)
        errors.append(manhattan_error_deg(plugin.process(state)["world_from_camera"], T))
        if frame.index == 0:
            plugin.T_abs_odom = turn @ plugin.T_abs_odom
            plugin.sigma_carried_deg = sigma_deg
    return errors


@pytest.mark.slow
def test_an_uncertain_first_orientation_gives_way_to_a_well_determined_one():
    """A carried orientation 20° off with σ = 10⁶° (nothing fixed its yaw) is replaced once the
    corridor's walls fix the yaw for drift_frames frames, although the departure is beyond
    max_departure_deg; the same orientation carried with σ = 0.1° stays (a well-determined one is
    not undone by a frame that departs 20°)."""
    uncertain = _errors_from_a_wrong_uncertain_start(1e6)
    assert uncertain[0] <= 2.0 and min(uncertain[1:5]) > 19.0 and max(uncertain[8:]) <= 2.0, np.round(uncertain, 1).tolist()
    certain = _errors_from_a_wrong_uncertain_start(0.1)
    assert min(certain[1:]) > 19.0, np.round(certain, 1).tolist()


@pytest.mark.slow
def test_a_first_yaw_from_lines_alone_is_taken_only_when_known():
    """Stairs-up 154: until the walls come into the depth range (frame 34) the yaw rests on ~10
    nearly image-horizontal stair-nosing and wall-foot lines whose yaw votes scatter ±5° from
    frame to frame. Frame 5's lines alone gave a yaw 3.35° off with σ 0.93°, which was then carried
    (2.67° off over frames 8–17). A yaw from lines alone is now the absolute frame's only when its
    σ is within line_gate_deg; until then the camera's front stays, claimed unknown."""
    [(plugin, _, manhattan)] = _manhattan_floor_with_true_motion("stairs-up", 154, [{}], frames=40)
    assert max(manhattan) <= 1.0, np.round(manhattan, 2).tolist()
    assert plugin.stats["line_estimates"] >= 34  # the planes left the yaw free: lines were tried
    assert plugin.sigma_carried_deg <= plugin.config.line_gate_deg  # the walls fixed it in the end


@pytest.mark.slow
def test_the_floor_stays_under_the_user_at_the_edge_of_a_stairway_going_down():
    """Stairs-down 14's straight walk with the true motion as the pose: from frame ~119 on the
    floor the user stands on is under the image's bottom edge, and the only horizontal plane in
    view is the stairwell's bottom, 0.96 m lower; once seen for floor_switch_frames it had
    replaced the carried floor (the camera 2.6 m above it, frames 124–160), which put the stair
    treads' edges 0.5 m up and grew them under the view into the user's path. A disagreeing
    plane now replaces the carried floor only when it is nearer than the carried one to the
    camera's height above the floor it last measured."""
    plugin = ManhattanFloor()
    plugin.open()
    offsets = []
    for frame, _, pose in _walk_with_true_motion("stairs-down", 14, frames=140):
        state = State(frame)
        state.set("pose", pose)
        offsets.append(plugin.process(state)["floor"].plane_camera[3] - frame.truth["floor_plane_camera"][3])
    assert len(offsets) == 140
    assert np.abs(offsets).max() <= 0.05, np.round(offsets, 2).tolist()


@pytest.mark.parametrize("seed, frames, planes_bound", [(52, (0, 6, 12), True), (100, (0, 2, 4), False)])
def test_texture_lines_do_not_set_the_yaw(seed, frames, planes_bound):
    """Wall-ahead's first frames with the far wall beyond the depth range and a plaster texture
    that gives ~50-90 LSD segments of <= 60 px spread over every yaw. Seed 52: a side wall of ~60
    points at the image's edge bounds the yaw to ~0.9 deg (above the line gate); the texture's
    densest cluster, 26.6 deg off, had won. Seed 100: only the floor in depth and the walls' foot
    missed by LSD; a cluster 18 deg off had won with 4.8x the median support of all yaws. Now the
    yaw stays the planes' own (52), or, with no evidence, the camera's front, as the absolute
    frame is defined (100), and is not claimed known: its sigma stays above the line gate."""
    sensor = sim.SimSensor(sim.SimConfig(scene="wall-ahead", seed=seed, depth_max=4.5))
    plugin = ManhattanFloor()
    plugin.open()
    errors, sigmas = [], []
    for i in frames:
        frame = sensor.frame_at(i)
        errors.append(manhattan_error_deg(plugin.process(State(frame))["world_from_camera"], frame.truth["world_from_camera"]))
        sigmas.append(plugin.sigma_carried_deg)
    assert max(errors) <= 1.0, np.round(errors, 2).tolist()
    assert plugin.stats["line_estimates"] == 3  # the planes left the yaw uncertain: lines were detected
    assert min(sigmas) > plugin.config.line_gate_deg and (max(sigmas) < 5.0) == planes_bound, sigmas
