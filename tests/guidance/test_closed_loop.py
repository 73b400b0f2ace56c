"""Closed loop in simulation: the sim walker follows the guidance of the previous frame, through
dense odometry, Manhattan floor and free space, to a floorplan destination in the corridor (issue
10's bar scene); it must arrive within 0.5 m without coming within 0.2 m of a wall or obstacle.
The full bar (10 seeds per scene, with and without drift) is benchmarks/guidance.py."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from navaid.tum import read_trajectory


@pytest.mark.slow
def test_walker_reaches_the_corridor_destination_without_touching_anything(navaid_run, tmp_path):
    from navaid_plugins.sim.sensor import make_scene
    from navaid_plugins.sim.truth import SceneTruth

    plan = SceneTruth(make_scene("corridor", 0)).floorplan
    floorplan = tmp_path / "corridor-0.yaml"
    floorplan.write_text(yaml.safe_dump(plan))
    goal = np.asarray(plan["destinations"]["east-end"], float)
    profile = {
        "name": "guidance-closed-loop",
        "sensor": {"plugin": "sim", "scene": "corridor", "seed": 0, "walker": "follow-guidance", "max_duration_s": 40},
        "estimators": [{"plugin": "dense-odometry"}],
        "scene": [
            {"plugin": "manhattan-floor"},
            {"plugin": "free-space", "max_range_m": 4.5},
            {"plugin": "guidance", "floorplan": str(floorplan), "destination": "east-end"},
        ],
        "outputs": [{"plugin": "truth-metrics"}],
    }
    result = navaid_run(profile, out_dir=tmp_path / "run")
    guidance = result.report["plugins"]["guidance"]
    metrics = result.report["plugins"]["truth-metrics"]["metrics"]
    _, gt = read_trajectory(tmp_path / "run" / "groundtruth.tum")
    true_end = gt[-1][:2, 3]
    assert guidance["arrived"], f"not arrived after {result.report['frames']} frames"
    assert np.linalg.norm(true_end - goal) <= 0.5
    assert metrics["collisions"] == 0 and metrics["clearance_min_m"] >= 0.2
    # the position guidance believes in at arrival is the true one (no drift injected here)
    assert np.linalg.norm(np.asarray(guidance["position_plan"]) - true_end) <= 0.3
