"""Scene files, the `navaid sim` commands and the sim-replay profile."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from navaid.cli import cli as navaid_cli
from navaid.testing import run_profile
from navaid_plugins.sim import SimConfig, SimSensor, make_scene
from navaid_plugins.sim.scene_yaml import dump_scene, load_scene

ROOT = Path(__file__).resolve().parents[2]

ROOM = """
name: test-room
start: [1.0, 2.0, 0]
items:
  - type: room
    bounds: [0, 0, {uniform: [5.0, 7.0]}, 4.0]
    height: 2.6
    material: poster
    floor: tiles
    doors: {N: [{at: 1.5, width: 0.9, leaf: ajar, ajar_deg: 45}]}
  - {type: table, center: [3.5, 3.2], size: [1.2, 0.6], height: 0.72, monitor_inches: 24, yaw_deg: 180}
  - {type: chair, center: [3.5, 2.5], yaw_deg: 90}
  - {type: box, center: [4.2, 0.5], size: [0.4, 0.4, {uniform: [0.3, 0.9]}]}
  - {type: stairs, start: [4.6, 1.6], direction: +x, width: 1.0, steps: 3, riser: 0.17, tread: 0.3}
paths:
  straight: [[1.0, 2.0], [3.0, 2.0]]
destinations: {door: [1.5, 3.5]}
"""


def test_yaml_scene_loads_and_seeds_vary_it(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text(ROOM)
    a, b, a2 = load_scene(path, seed=1), load_scene(path, seed=2), load_scene(path, seed=1)
    assert a.fingerprint() == a2.fingerprint() and a.fingerprint() != b.fingerprint()
    labels = {it.label for it in a.items}
    assert {"wall", "doorway", "table", "monitor", "chair", "parallelepiped", "stairway", "ground"} <= labels
    sensor = SimSensor(SimConfig(scene=str(path), seed=1))
    f = sensor.frame_at(0)
    assert (f.depth > 0).mean() > 0.5
    assert f.truth["floorplan"]["destinations"] == {"door": [1.5, 3.5]}


def test_bad_scene_file_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nitems:\n  - {type: sofa, center: [0, 0]}\n")
    from navaid import SensorError

    with pytest.raises(SensorError, match="unknown scene item type 'sofa'"):
        SimSensor(SimConfig(scene=str(path)))
    with pytest.raises(SensorError, match="unknown sim scene 'atrium'"):
        SimSensor(SimConfig(scene="atrium"))


@pytest.mark.parametrize("name", ["office", "stairs-down"])
def test_dumped_builtin_scene_loads_back_identically(tmp_path, name):
    scene = make_scene(name, 4)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(dump_scene(scene)))
    back = load_scene(path)
    assert _same_boxes(scene, back)
    assert [(it.label, it.role, it.footprint_each) for it in back.items] == [(it.label, it.role, it.footprint_each) for it in scene.items]
    a = SimSensor(SimConfig(scene=name, seed=4)).frame_at(20)
    b = SimSensor(SimConfig(scene=str(path), seed=4)).frame_at(20)
    assert np.abs(a.truth["depth_clean"] - b.truth["depth_clean"]).max() < 1e-4
    assert (a.truth["labels"] != b.truth["labels"]).mean() < 1e-3


def _same_boxes(a, b) -> bool:
    boxes = lambda s: np.array([[*bx.center, *bx.size, bx.yaw] for it in s.items for bx in it.boxes])
    return np.allclose(boxes(a), boxes(b), atol=1e-8)


def test_floorplan_command(tmp_path):
    out = tmp_path / "office.yaml"
    result = CliRunner().invoke(navaid_cli, ["sim", "floorplan", "office", "--seed", "3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    plan = yaml.safe_load(out.read_text())
    assert plan["scene"] == "office"
    walls = np.asarray(plan["walls"])
    assert walls.ndim == 3 and walls.shape[1:] == (2, 2) and len(walls) >= 16
    assert {"door", "far-corner"} <= set(plan["destinations"])
    # the same walls as the frames' truth
    truth = SimSensor(SimConfig(scene="office", seed=3)).frame_at(0).truth["floorplan"]
    assert np.allclose(walls, np.asarray(truth["walls"]))
    export = tmp_path / "scene.yaml"
    result = CliRunner().invoke(navaid_cli, ["sim", "export", "office", "--seed", "3", "--out", str(export)])
    assert result.exit_code == 0, result.output
    assert load_scene(export).name == "office"


def test_sim_replay_profile_runs(tmp_path):
    result = run_profile(ROOT / "profiles" / "sim-replay.yaml", out_dir=tmp_path, max_frames=12,
                         overrides=["sensor.scene=wall-ahead"])
    assert result.exit_code == 0 and result.frames == 12
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["sensor"]["scene"] == "wall-ahead" and report["sensor"]["collision_frames"] == 0
    gt = (tmp_path / "groundtruth.tum").read_text().split("\n")
    assert len([line for line in gt if line and not line.startswith("#")]) == 12


def test_realtime_closed_loop_walker_runs(tmp_path):
    """Realtime mode (sensor on its own thread, feedback from the processing thread)."""
    profile = {
        "name": "sim-realtime",
        "sensor": {"plugin": "sim", "scene": "corridor", "walker": "follow-guidance", "mode": "tof", "frames": 15},
        "run": {"mode": "realtime", "rate": 4.0},
    }
    result = run_profile(profile, out_dir=tmp_path)
    assert result.exit_code == 0 and result.frames >= 3
    assert result.report["sensor"]["walked_m"] > 0
