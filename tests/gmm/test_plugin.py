"""The ``gmm-recognizer`` scene plugin in pipelines: the navaid contract (conformance), its
objects and waypoints with and without upstream orientation, and the ``navaid gmm`` commands."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navaid import SceneObject, Waypoint
from navaid.testing import check_conformance, run_profile
from navaid_plugins.gmm_recognizer.model import SHIPPED_MODEL, load_metadata

from ..conftest import run_navaid
from .conftest import SR4000_Y1, data_path


def _sim_profile(**sensor) -> dict:
    return {
        "name": "gmm-sim",
        "sensor": {"plugin": "sim", "scene": "corridor", "mode": "tof", "camera_height": 0.8, "pitch_deg": 25, "frames": 3, **sensor},
        "scene": [{"plugin": "gmm-recognizer"}],
        "run": {"mode": "offline", "write_state": True},
    }


def test_conformance_on_sim_frames(tmp_path):
    assert check_conformance("gmm-recognizer", _sim_profile(), tmp_path, max_frames=3) == []


def test_objects_in_a_pipeline(tmp_path):
    result = run_profile(_sim_profile(frames=2), out_dir=tmp_path / "run")
    assert not result.report["error_counts"]
    rows = [json.loads(line) for line in (tmp_path / "run" / "state.jsonl").read_text().splitlines()]
    assert len(rows) == 2
    labels = {o["label"] for row in rows for o in row.get("objects") or []}
    assert "ground" in labels


def test_waypoints_use_world_from_camera():
    from navaid import State
    from navaid_plugins.gmm_recognizer.plugin import GmmRecognizer

    from .conftest import labelled

    lf = labelled("doorway", 0, kind="type1", seed=0)
    plugin = GmmRecognizer()
    plugin.open()
    state = State(lf.frame)
    out = plugin.process(state)
    assert all(isinstance(o, SceneObject) for o in out["objects"])
    door = [o for o in out["objects"] if o.label == "doorway"]
    assert door, "the doorway was not recognised"
    T = lf.frame.ground_truth_pose
    state.world_from_camera = T
    out_abs = plugin.process(state)
    wps = [w for w in out_abs["waypoints"] if w.kind == "doorway"]
    assert wps and all(isinstance(w, Waypoint) for w in wps)
    truth = [o for o in lf.objects if o.cls == "doorway"][0].T_world_object[:2, 3]
    assert min(np.linalg.norm(w.position_abs - truth) for w in wps) < 0.4
    obj = door[0]
    assert obj.distance == pytest.approx(math.hypot(obj.position_camera[0], obj.position_camera[2]), abs=0.6)
    assert 0.0 <= obj.confidence <= 1.0 and obj.extent.shape == (3,)
    plugin.close()


def test_sr4000_recording_runs(tmp_path):
    path = data_path(SR4000_Y1)
    profile = {
        "name": "gmm-sr4000",
        "sensor": {"plugin": "recording", "path": str(path)},
        "scene": [{"plugin": "gmm-recognizer"}],
        "run": {"mode": "offline"},
    }
    result = run_profile(profile, out_dir=tmp_path / "run")
    assert not result.report["error_counts"]


def test_shipped_model_is_versioned_and_records_its_command():
    meta = load_metadata(SHIPPED_MODEL)
    assert meta["version"] == 1 and meta["command"].startswith("navaid gmm train")
    assert SHIPPED_MODEL.stat().st_size < 200_000
    assert set(meta["training"]["components"]) == {"doorway", "hallway", "stairway", "parallelepiped", "monitor", "table", "ground", "wall"}


@pytest.mark.slow
def test_gmm_eval_cli_prints_rates_as_json():
    proc = run_navaid("gmm", "eval", "--scenes", "1", "--seed", "3", "--json", timeout=600)
    assert proc.returncode == 0, proc.stderr
    rates = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(rates) == {"type1", "type2"}
    assert set(rates["type2"]) == {"doorway", "hallway", "stairway", "parallelepiped", "monitor", "table", "ground", "wall"}
    assert all(v in (0.0, 1.0) for v in rates["type2"].values())


@pytest.mark.slow
def test_gmm_train_cli_writes_a_model(tmp_path):
    out = tmp_path / "m.json"
    proc = run_navaid("gmm", "train", "--out", str(out), "--seeds", "0", "--scenes", "6", "--modes", "tof", "--threshold", "0.2", timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    meta = load_metadata(out)
    assert meta["command"].startswith("navaid gmm train --out")
