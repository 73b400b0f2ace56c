"""Scenes of the GMM recogniser: dimensions within issue 7's ranges, determinism, Type I / Type II
disjointness, camera ranges, and rendered labels (every class present, plausible fractions)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from navaid_plugins.gmm_recognizer.scenes import CLASSES, NO_CLASS, build_scene, draw_specs, render_spec, save_preview
from navaid_plugins.gmm_recognizer.scenes_camera import MOUNTS, coverage
from navaid_plugins.gmm_recognizer.scenes_sites import RANGES

N_DRAW = 40  # specs per class and kind for the (render-free) range checks


def _within(value: float, bounds: tuple[float, float]) -> bool:
    return bounds[0] - 1e-9 <= value <= bounds[1] + 1e-9


def _check_dims(cls: str, d: dict) -> None:
    r = RANGES[cls]
    if cls == "stairway":
        assert isinstance(d["steps"], int) and _within(d["steps"], r["steps"])
        assert _within(d["riser"], r["riser"]) and _within(d["tread"], r["tread"]) and _within(d["width"], r["width"])
        assert isinstance(d["up"], bool)
    elif cls == "doorway":
        assert _within(d["width"], r["width"]) and _within(d["height"], r["height"])
        assert d["leaf"] in ("open", "ajar") and 20 <= d["ajar_deg"] <= 70
    elif cls == "hallway":
        assert _within(d["width"], r["width"])
    elif cls == "table":
        assert _within(d["height"], r["height"])
        assert _within(d["top_length"], r["top_length"]) and _within(d["top_depth"], r["top_depth"])
    elif cls == "monitor":
        assert _within(d["inches"], r["inches"]) and _within(d["desk_height"], r["desk_height"])
    elif cls == "parallelepiped":
        assert _within(d["count"], r["count"]) and len(d["sides"]) == d["count"]
        assert d["stacked"] == (d["count"] > 1)
        assert all(_within(s, r["side"]) for box in d["sides"] for s in box)


@pytest.mark.parametrize("kind", ["type1", "type2"])
@pytest.mark.parametrize("cls", CLASSES)
def test_dimensions_and_camera_within_ranges(cls, kind):
    specs = draw_specs(cls, N_DRAW, seed=5, kind=kind)
    assert [s.index for s in specs] == list(range(N_DRAW))
    for s in specs:
        assert s.cls == cls and s.kind == kind and s.mode == "tof"
        _check_dims(cls, s.dims)
        assert _within(s.camera_height, MOUNTS[s.mount])
        assert _within(s.pitch_deg, (0.0, 40.0))
        assert abs(math.degrees(s.yaw)) <= 36.0  # facing +x within the sim's ±30° and the 5° jitter
        T = s.world_from_camera
        assert np.isclose(T[2, 3], s.camera_height)
        # optical axis pitched down by `pitch`, no roll (camera x horizontal)
        assert np.isclose(math.asin(-T[2, 2]), s.pitch, atol=1e-9) and abs(T[2, 0]) < 1e-9
    mounts = {s.mount for s in specs}
    assert mounts == {"cane", "head"}
    pitches = np.array([s.pitch_deg for s in specs])
    assert pitches.min() < 12 and pitches.max() > 28  # spread over the 0–40° range


def test_ranges_are_covered_over_many_scenes():
    """The draws reach both ends of each range (not a narrow sub-range)."""
    stairs = draw_specs("stairway", 150, seed=1, kind="type2")
    steps = {s.dims["steps"] for s in stairs}
    assert steps == set(range(3, 13))
    assert {s.dims["up"] for s in stairs} == {True, False}
    risers = [s.dims["riser"] for s in stairs]
    assert min(risers) < 0.155 and max(risers) > 0.195
    doors = draw_specs("doorway", 60, seed=1, kind="type2")
    assert {s.dims["leaf"] for s in doors} == {"open", "ajar"}
    boxes = draw_specs("parallelepiped", 60, seed=1, kind="type2")
    assert {s.dims["count"] for s in boxes} == {1, 2, 3}
    heights = [s.camera_height for s in boxes + doors + stairs]
    assert min(heights) < 0.65 and max(heights) > 1.75


@pytest.mark.parametrize("kind", ["type1", "type2"])
def test_deterministic_per_seed(kind):
    for cls in CLASSES:
        a = draw_specs(cls, 6, seed=3, kind=kind)
        b = draw_specs(cls, 6, seed=3, kind=kind)
        assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
        assert [s.to_dict() for s in draw_specs(cls, 3, seed=3, kind=kind)] == [s.to_dict() for s in a[:3]]
    spec = draw_specs("stairway", 1, seed=3, kind=kind)[0]
    f1, f2 = render_spec(spec), render_spec(spec)
    assert np.array_equal(f1.frame.depth, f2.frame.depth) and np.array_equal(f1.labels, f2.labels)


def test_seeds_draw_new_sets():
    for cls in CLASSES:
        t2a = draw_specs(cls, 5, seed=0, kind="type2")
        t2b = draw_specs(cls, 5, seed=1, kind="type2")
        assert all(x.layout != y.layout for x in t2a for y in t2b)
        # Type I: the same scenes for every seed, new views for another seed
        t1a = draw_specs(cls, 5, seed=0, kind="type1")
        t1b = draw_specs(cls, 5, seed=1, kind="type1")
        assert [(x.dims, x.layout) for x in t1a] == [(y.dims, y.layout) for y in t1b]
        assert all(x.position != y.position for x, y in zip(t1a, t1b))


def test_type1_and_type2_are_disjoint():
    for cls in CLASSES:
        t1 = draw_specs(cls, 20, seed=0, kind="type1")
        layouts1 = {repr((s.dims, s.layout)) for s in t1}
        assert len(layouts1) == 20
        for seed in (0, 7):
            t2 = draw_specs(cls, 20, seed=seed, kind="type2")
            assert layouts1.isdisjoint({repr((s.dims, s.layout)) for s in t2})
            assert {s.scene_entropy for s in t1}.isdisjoint({s.scene_entropy for s in t2})


# least rendered image fraction of the main class (ToF view; the cover check at drawing time asks
# for 3% per part group without occlusion, 1.5% for monitors)
MIN_FRACTION = {"monitor": 0.01, "wall": 0.1, "ground": 0.1}


@pytest.mark.parametrize("cls", CLASSES)
def test_rendered_labels(cls, tmp_path):
    specs = draw_specs(cls, 3, seed=11, kind="type2")
    frames = [render_spec(s) for s in specs]
    for lf in frames:
        f = lf.frame
        h, w = f.depth.shape
        assert (h, w) == (144, 176) and f.intrinsics.width == 176
        assert lf.labels.shape == (h, w) and lf.labels.dtype == np.uint8
        assert lf.points_camera.shape == (h, w, 3) and lf.points_camera.dtype == np.float32
        valid = f.depth > 0
        assert np.array_equal(np.isfinite(lf.points_camera[..., 2]), valid)
        assert np.allclose(lf.points_camera[valid][:, 2], f.depth[valid])
        assert valid.mean() > 0.8
        frac = lf.class_fractions()
        assert set(frac) <= set(CLASSES)
        assert "ground" in frac or "wall" in frac
        assert frac.get(cls, 0.0) >= MIN_FRACTION.get(cls, 0.02), (lf.spec.to_dict(), frac)
        assert set(lf.label_names.values()) <= set(CLASSES)
        assert {"ground", "wall"} <= set(lf.label_names.values())  # walls and ground in every scene
        assert lf.class_labels.max() < len(CLASSES) or NO_CLASS in lf.class_labels
        # accelerometer: gravity (specific force up) in the camera frame
        acc = np.array(f.imu[0].accel)
        up_cam = f.ground_truth_pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        assert np.linalg.norm(acc) == pytest.approx(9.81, abs=0.2)
        assert np.dot(acc / np.linalg.norm(acc), up_cam) > 0.999
        # the main object's truth: its label ids are in view and carry its class
        main = [o for o in lf.objects if o.cls == cls]
        assert main and all(lf.label_names[i] == cls for o in main for i in o.label_ids)
        seen = set(np.unique(lf.labels))
        assert any(i in seen for o in main for i in o.label_ids)
    out = save_preview(frames, tmp_path / f"{cls}.png")
    assert out.stat().st_size > 10_000


def test_labels_follow_table2_models():
    """Doorway: the wall with the opening, leaf unlabelled; hallway: both side walls;
    stairway: the steps, the stairwell walls are walls."""
    door = render_spec(draw_specs("doorway", 1, seed=2, kind="type2")[0])
    names = set(door.label_names.values())
    assert "doorway" in names and "wall" in names
    truth = door.frame.truth
    leaf = [o for o in truth["obstacles"] if o["name"].endswith("door-leaf")]
    assert leaf and leaf[0]["id"] == 0 and leaf[0]["label"] is None
    hall = render_spec(draw_specs("hallway", 1, seed=2, kind="type2")[0])
    (obj,) = [o for o in hall.objects if o.cls == "hallway"]
    assert len(obj.label_ids) == 2 and set(obj.label_ids) <= set(np.unique(hall.labels))
    assert obj.extent[1] == pytest.approx(hall.spec.dims["width"])
    stairs = draw_specs("stairway", 8, seed=2, kind="type2")
    lf = render_spec(next(s for s in stairs if s.dims["up"]))
    (st,) = [o for o in lf.objects if o.cls == "stairway"]
    d = lf.spec.dims
    assert st.extent[2] == pytest.approx(d["steps"] * d["riser"])
    # every stairway pixel sees a tread (height a multiple of the riser) or a riser (at a multiple
    # of the tread from the first riser along the flight): noise-free depth, world frame
    T = lf.frame.ground_truth_pose
    intr = lf.frame.intrinsics
    v, u = np.nonzero(np.isin(lf.labels, st.label_ids))
    z = lf.frame.truth["depth_clean"][v, u]
    cam = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    world = cam @ T[:3, :3].T + T[:3, 3]
    rise = world[:, 2] / d["riser"]
    run = (world[:, 0] - st.T_world_object[0, 3]) / d["tread"]
    on_tread = np.abs(rise - np.round(rise)) * d["riser"] < 1e-3
    on_riser = np.abs(run - np.round(run)) * d["tread"] < 1e-3
    assert len(z) > 200 and (on_tread | on_riser).mean() > 0.99
    assert on_tread.mean() > 0.05 and on_riser.mean() > 0.05


def test_rgbd_mode_and_coverage():
    spec = dataclasses.replace(draw_specs("table", 1, seed=4, kind="type2")[0], mode="rgbd")
    lf = render_spec(spec)
    assert lf.frame.depth.shape == (480, 640) and lf.frame.color is not None
    frac = lf.class_fractions()
    assert frac["table"] > 0.02
    tof = render_spec(dataclasses.replace(spec, mode="tof"))
    scene, objects = build_scene(spec)
    table_boxes = [b for k in objects[0].items for b in scene.items[k].boxes]
    est = coverage(table_boxes, spec.world_from_camera)
    # un-occluded projection ≥ what the renderer labels (the table occludes only itself here)
    assert est >= tof.class_fractions()["table"] - 0.01


def test_door_leaf_hides_a_side_of_the_opening_from_the_coverage():
    """A leaf swung into the camera's room is an occluder: each side of the opening must cover
    its minimum fraction of the image where the leaf does not hide it."""
    from navaid_plugins.gmm_recognizer.scenes import _site
    from navaid_plugins.gmm_recognizer.scenes_sites import MIN_COVER

    checked = 0
    for spec in draw_specs("doorway", 12, seed=3, kind="type2"):
        site = _site(spec.cls, spec.dims, spec.layout, spec.scene_entropy)
        if spec.dims["side"] != 1:
            assert site.occluders == []
            continue
        assert site.occluders
        T = spec.world_from_camera
        for boxes, need, _ in site.cover_groups():
            seen = coverage(boxes, T, occluders=site.occluders)
            assert need == MIN_COVER and seen >= need
            assert seen <= coverage(boxes, T) + 1e-9
        checked += 1
    assert checked >= 3


def test_table_tops_show_their_upper_face_and_box_stacks_their_outline():
    """A table's (and a desk's) top counts only its upper face towards its cover (a camera at or
    below the top sees only its 3 cm edge); a box stack and the floor it stands on leave at least
    MIN_COVER of the image to the rest of the room (applied to Type I and Type II alike)."""
    from navaid_plugins.gmm_recognizer.scenes import _site
    from navaid_plugins.gmm_recognizer.scenes_sites import MIN_COVER, UP

    for kind in ("type1", "type2"):
        for spec in draw_specs("table", 10, seed=3, kind=kind):
            site = _site(spec.cls, spec.dims, spec.layout, spec.scene_entropy)
            (top, need, face), = site.cover_groups()
            assert face is UP and need == MIN_COVER
            assert coverage(top, spec.world_from_camera, normal=UP) >= need
            assert spec.camera_height > spec.dims["height"]  # the upper face faces the camera
        for spec in draw_specs("parallelepiped", 10, seed=3, kind=kind):
            site = _site(spec.cls, spec.dims, spec.layout, spec.scene_entropy)
            (group, free), = site.backdrop
            assert free == MIN_COVER and len(group) > spec.dims["count"]  # the boxes and the floor
            assert coverage(group, spec.world_from_camera) <= 1.0 - free


def test_cover_counts_only_what_the_tof_measures():
    """A cover group counts only its faces' parts within MEASURED_DEPTH_M of the camera and seen
    within MEASURED_INCIDENCE_DEG of their normal (the same rule for Type I and Type II draws):
    a wall 6 m ahead and a floor 10 cm below the camera add nothing; a wall 2 m ahead, seen
    face-on, counts whole."""
    from navaid_plugins.gmm_recognizer.scenes_camera import MEASURED_DEPTH_M, MEASURED_INCIDENCE_DEG, camera_pose
    from navaid_plugins.sim.scene import Box

    T = camera_pose(1.0, 0.0, 0.0, 0.0, 0.0)  # 1 m high, level, facing +x
    near_wall = [Box((2.05, 0.0, 1.0), (0.1, 6.0, 4.0), 0.0, "plain")]
    far_wall = [Box((6.05, 0.0, 1.0), (0.1, 20.0, 4.0), 0.0, "plain")]
    whole = coverage(near_wall, T)
    assert whole > 0.9 and abs(coverage(near_wall, T, measured=True) - whole) < 1e-6
    assert coverage(far_wall, T) > 0.9 and coverage(far_wall, T, measured=True) == 0.0
    # a floor 10 cm below a level camera: within 80° of its normal only within 0.57 m of the foot
    low = camera_pose(0.1, math.radians(30.0), 0.0, 0.0, 0.0)
    floor = [Box((3.0, 0.0, -0.05), (6.0, 6.0, 0.1), 0.0, "tiles")]
    reach = 0.1 * math.tan(math.radians(MEASURED_INCIDENCE_DEG))
    assert reach < MEASURED_DEPTH_M[0] + 0.1 and coverage(floor, low) > 0.3
    assert coverage(floor, low, measured=True) < 0.02
    for cls in ("hallway", "table", "stairway"):
        from navaid_plugins.gmm_recognizer.scenes import _site

        for spec in draw_specs(cls, 6, seed=2, kind="type2"):
            site = _site(spec.cls, spec.dims, spec.layout, spec.scene_entropy)
            for boxes, need, face in site.cover_groups():
                seen = coverage(boxes, spec.world_from_camera, occluders=site.occluders, normal=face, measured=True)
                assert need <= seen <= coverage(boxes, spec.world_from_camera, occluders=site.occluders, normal=face) + 1e-9
