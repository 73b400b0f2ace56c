"""Ground truth: the free-space polygon (FoV wedge, range, disjoint from walls and obstacles, and
agreeing with an independent line-of-sight test), the floor plane against the depth, labels,
obstacles, the floorplan, the built-in paths' clearance and the start's clear blind zone."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import yaml
from shapely.geometry import LineString, Point, Polygon

from navaid_plugins.sim import SimConfig, SimSensor, builtin, make_scene
from navaid_plugins.sim.scene_yaml import dump_scene
from navaid_plugins.sim.scene import CLASS_NAMES
from navaid_plugins.sim.trajectory import PathWalk
from navaid_plugins.sim.truth import MAX_RANGE_M, SceneTruth, ViewTruth, depth_limit_line

from .conftest import SCENES
from .test_render import backproject


def solids(scene) -> list[Polygon]:
    """Floor-plan polygons of everything that blocks walking: walls below the clearance height
    and the obstacles (computed here from the scene's boxes, not from SceneTruth)."""
    out = []
    for item in scene.items:
        if item.role == "wall":
            out += [Polygon(b.footprint()) for b in item.boxes if b.z_min < scene.clearance_height]
        elif item.role == "obstacle" and item.z_min < scene.clearance_height:
            out += [Polygon(b.footprint()) for b in item.boxes] if item.footprint_each else [Polygon(item.footprint())]
    return out


@pytest.mark.parametrize("name", SCENES)
def test_free_space_polygon_is_sane(straight_frames, name):
    sensor, frames = straight_frames[name]
    solid = shapely.union_all(solids(sensor.scene))
    rng = np.random.default_rng(0)
    for f in frames:
        t = f.truth
        poly_xy = t["free_space_abs"]
        assert poly_xy.ndim == 2 and poly_xy.shape[1] == 2 and len(poly_xy) >= 3
        poly = Polygon(poly_xy)
        assert poly.is_valid and poly.area > 0.3
        assert poly.exterior.is_ccw
        o = t["camera_floor_xy"]
        yaw = t["camera_yaw"]
        right, left = t["fov_half_angles"]
        rel = poly_xy - o
        far = np.hypot(rel[:, 0], rel[:, 1])
        ang = (np.arctan2(rel[:, 1], rel[:, 0]) - yaw + np.pi) % (2 * np.pi) - np.pi
        assert far.max() <= MAX_RANGE_M + 1e-6
        off = far > 1e-6
        assert (ang[off] >= -right - 1e-5).all() and (ang[off] <= left + 1e-5).all()
        # disjoint from walls and obstacles
        assert poly.intersection(solid).area < 1e-4
        for ob in t["obstacles"]:
            assert poly.intersection(Polygon(ob["footprint_abs"])).area < 1e-6
        # an independent visibility test: a point of the wedge within range is in the polygon
        # exactly when the sight line from the camera's floor point crosses no solid
        agree, n = 0, 0
        for _ in range(300):
            a = rng.uniform(-right, left) + yaw
            r = rng.uniform(0.05, MAX_RANGE_M)
            p = o + r * np.array([math.cos(a), math.sin(a)])
            line = LineString([o, p])
            visible = line.intersection(solid).length < 1e-9
            if abs(poly.exterior.distance(Point(p))) < 0.02:
                continue  # on the boundary within numerical tolerance
            n += 1
            agree += visible == poly.contains(Point(p))
        assert agree / n > 0.99, f"{name}: the polygon agrees with line of sight on {agree}/{n} points"


@pytest.mark.parametrize("name", SCENES)
def test_floor_plane_matches_depth(straight_frames, name):
    sensor, frames = straight_frames[name]
    floor_ids = [i for i, it in sensor.scene.item_label_ids().items() if sensor.scene.items[i].role == "ground" and abs(sensor.scene.items[i].z_max) < 1e-9]
    ids = [sensor.scene.item_label_ids()[i][0] for i in floor_ids]
    for f in frames:
        plane = np.asarray(f.truth["floor_plane_camera"])
        n, d = plane[:3], plane[3]
        assert np.linalg.norm(n) == pytest.approx(1.0)
        assert n[1] < -0.5, "the floor normal points up (−y in the camera frame)"
        assert d == pytest.approx(f.ground_truth_pose[2, 3])
        mask = np.isin(f.truth["labels"], ids)
        clean = backproject(np.where(mask, f.truth["depth_clean"], 0), f.intrinsics)
        assert len(clean) > 1000
        assert np.abs(clean @ n + d).max() < 1e-4
        noisy = backproject(np.where(mask, f.depth, 0), f.intrinsics)
        centred = noisy - noisy.mean(axis=0)
        normal = np.linalg.svd(centred, full_matrices=False)[2][2]
        normal *= np.sign(normal @ n)
        assert math.degrees(math.acos(min(1.0, normal @ n))) < 1.0
        assert abs(-noisy.mean(axis=0) @ normal - d) < 0.02


@pytest.mark.parametrize("name", SCENES)
def test_labels_obstacles_walls(straight_frames, name):
    sensor, frames = straight_frames[name]
    for f in frames:
        t = f.truth
        names = t["label_names"]
        assert set(names.values()) <= set(CLASS_NAMES)
        assert set(np.unique(t["labels"])) <= {0, *names}
        assert "ground" in {names[i] for i in np.unique(t["labels"]) if i}
        for ob in t["obstacles"]:
            assert ob["footprint_abs"].shape == (4, 2)
            assert ob["label"] in CLASS_NAMES and names[ob["id"]] == ob["label"]
            assert ob["height"] > ob["z_min"]
        assert t["walls"] and all(np.asarray(w).shape == (2, 2) for w in t["walls"])
        plan = t["floorplan"]
        assert len(plan["walls"]) == len(t["walls"]) and plan["destinations"]
    if name.startswith("stairs"):
        steps = [o for o in frames[0].truth["obstacles"] if o["label"] == "stairway"]
        assert len(steps) >= 3
        tops = sorted(o["height"] for o in steps)
        risers = np.diff(tops)
        assert ((risers > 0.149) & (risers < 0.201)).all()
        if name == "stairs-down":
            assert max(tops) < 0


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_paths_and_destinations_are_clear(name, seed):
    scene = make_scene(name, seed)
    truth = SceneTruth(scene)
    assert abs(scene.start[2]) < math.radians(30)
    for kind, path in scene.paths.items():
        walk = PathWalk(path, 1.0, 0.64, 1)
        first_yaw = walk.body(0.0)[2]
        assert abs(first_yaw) < math.radians(30), f"{kind} starts facing {math.degrees(first_yaw):.0f}°"
        ts = np.arange(0.0, walk.duration, 0.05)
        clear = min(truth.clearance(walk.body(t)[:2]) for t in ts)
        # 0.45 m everywhere but in doorways (≥ 0.76 m wide: half of it, less the door leaf)
        assert clear > 0.34, f"{name}/{kind} (seed {seed}) passes {clear:.2f} m from an obstacle"
    for dest, xy in scene.destinations.items():
        assert truth.clearance(xy) > 0.4, f"{name}: destination {dest} is {truth.clearance(xy):.2f} m from an obstacle"


def test_view_truth_computes_deferred_entries_once_on_first_read():
    calls = []

    def compute():
        calls.append(1)
        return {"poly": np.arange(4.0), "other": 2}

    t = ViewTruth({"a": 1}, ("poly", "other"), compute)
    assert len(t) == 3 and "poly" in t and "zzz" not in t and t["a"] == 1 and t.get("a") == 1
    t["b"] = 5
    t.update(c=6)
    assert not calls
    assert t.get("poly")[2] == 2.0
    assert len(calls) == 1
    assert list(t) == ["a", "b", "c", "poly", "other"] and t["other"] == 2
    assert len(calls) == 1
    # a deferred key set before it is computed keeps the value set
    u = ViewTruth({}, ("x", "y"), lambda: {"x": 1, "y": 2})
    u["x"] = 10
    assert dict(u) == {"x": 10, "y": 2} and len(u) == 2


def test_view_truth_is_a_plain_dict_to_readers():
    import copy
    import json
    import pickle

    from navaid.recording import _tagged, _untagged

    def make():
        return ViewTruth({"a": np.eye(2)}, ("poly",), lambda: {"poly": np.ones((3, 2))})

    t = make()
    assert {**make()}.keys() == {"a", "poly"}
    assert dict(make().items()).keys() == {"a", "poly"}
    assert set(make().keys()) == {"a", "poly"} and len(list(make().values())) == 2
    assert type(pickle.loads(pickle.dumps(make()))) is dict
    assert copy.deepcopy(make())["poly"].shape == (3, 2) and type(make().copy()) is dict
    assert (make() | {"b": 1}).keys() == {"a", "poly", "b"}
    assert ({"b": 1} | make()).keys() == {"a", "poly", "b"}
    back = _untagged(json.loads(json.dumps(_tagged(t))))
    assert np.array_equal(back["poly"], np.ones((3, 2)))
    plain = {"a": 1, "poly": 2}
    assert ViewTruth({"a": 1}, ("poly",), lambda: {"poly": 2}) == plain
    assert not (ViewTruth({"a": 1}, ("poly",), lambda: {"poly": 3}) == plain)


def test_sensed_free_space_equals_its_own_visibility_polygon(straight_frames):
    """Each polygon of a view equals the one computed alone; the sensed one is cut at the floor
    line at the depth range."""
    sensor, frames = straight_frames["office"]
    truth = SceneTruth(sensor.scene)
    for f in frames:
        t = f.truth
        right, left = t["fov_half_angles"]
        limit = depth_limit_line(t["world_from_camera"], t["sensed_depth_m"])
        alone = truth.visibility_polygon(t["camera_floor_xy"], t["camera_yaw"], right, left, limit=limit)
        assert np.array_equal(alone, t["free_space_sensed_abs"])
        full = truth.visibility_polygon(t["camera_floor_xy"], t["camera_yaw"], right, left)
        assert np.array_equal(full, t["free_space_abs"])


def test_sensed_free_space_ends_at_the_depth_range(straight_frames):
    """The sensed polygon holds floor points at most ``sensed_depth_m`` deep along the optical
    axis (a structured-light camera's range), reaches that depth where the view is open, and
    lies within the 10 m polygon; at the view's edges it reaches farther than the range's
    horizontal distance straight ahead (a line across the view, not a circle)."""
    sensor, frames = straight_frames["office"]
    depth_max = sensor.config.depth_max
    deepest, beyond = [], []
    for f in frames:
        t = f.truth
        T = t["world_from_camera"]
        xy = np.asarray(t["free_space_sensed_abs"])
        depth = (np.column_stack([xy, np.zeros(len(xy))]) - T[:3, 3]) @ T[:3, 2]
        assert depth.max() <= depth_max + 1e-6
        deepest.append(depth.max())
        assert Polygon(t["free_space_abs"]).buffer(1e-6).contains(Polygon(xy))
        ahead = np.hypot(*(xy - t["camera_floor_xy"]).T)
        beyond.append(ahead.max() - (depth_max + T[2, 2] * T[2, 3]) / np.hypot(*T[:2, 2]))
    assert np.median(deepest) == pytest.approx(depth_max, abs=1e-6)
    assert np.median(beyond) > 0.2


def _pixels_of_items(scene, tmp_path) -> dict[int, int]:
    """{item index: its pixels in the first frame} of ``scene`` seen by the default head camera
    (the scene written as a YAML file and walked by the sim sensor, noise off)."""
    path = tmp_path / f"{scene.name}.yaml"
    path.write_text(yaml.safe_dump(dump_scene(scene), sort_keys=False))
    labels = SimSensor(SimConfig(scene=str(path), trajectory="straight", noise=False)).frame_at(0).truth["labels"]
    counts = np.bincount(np.asarray(labels).ravel(), minlength=256)
    return {k: int(counts[i]) for k, (i, _) in scene.item_label_ids().items() if i}


@pytest.mark.parametrize("name, seed", [("corridor", 13), ("corridor", 22), ("cluttered", 80), ("office", 102)])
def test_the_start_blind_zone_is_cleared_of_obstacles_no_frame_shows(name, seed, tmp_path):
    """A builder's obstacle standing below the start view's bottom row is in no pixel of the
    first frame and is left out of the built scene; every obstacle left in the start's view
    wedge within the blind zone's reach shows in the first frame (the geometric rule agrees with
    the renderer)."""
    raw, built = builtin.build(name, seed, clear_start=False), make_scene(name, seed)
    hidden = [k for k, item in enumerate(raw.items) if builtin.hidden_at_start(item, raw.start)]
    assert len(hidden) == 1 and len(built.items) == len(raw.items) - 1
    assert raw.items[hidden[0]] not in built.items
    pixels = _pixels_of_items(raw, tmp_path)
    assert pixels.get(hidden[0], 0) == 0, f"{raw.items[hidden[0]].name} shows in {pixels[hidden[0]]} pixels"
    sx, sy, _ = built.start
    near = Polygon([(sx, sy), (sx + 2.2, sy - 2.2 * math.tan(builtin.HALF_FOV_RAD)), (sx + 2.2, sy + 2.2 * math.tan(builtin.HALF_FOV_RAD))])
    pixels = _pixels_of_items(built, tmp_path)
    for k, item in enumerate(built.items):
        if item.role == "obstacle" and item.label and near.intersection(Polygon(item.footprint())).area > 0.01:
            assert pixels[k] > 0, f"{item.name} in the start's blind zone shows in no pixel"


def test_most_scenes_keep_every_item():
    """Clearing the start's blind zone leaves the builders' scenes of seeds 0–9 as drawn."""
    for seed in range(10):
        for name in SCENES:
            assert make_scene(name, seed).items == builtin.build(name, seed, clear_start=False).items, (name, seed)
