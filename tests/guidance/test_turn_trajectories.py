"""Issue 10's heading bar on the sim's `turn` trajectories (one real 90° turn each): the whole
helmet chain (dense odometry, Manhattan floor, free space, guidance on the Manhattan axis) changes
its Manhattan heading exactly once, never back and forth."""

from __future__ import annotations

import pytest

from navaid.testing import run_profile

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("scene", ["corridor", "office", "doorway"])
def test_the_manhattan_heading_changes_once_on_a_turn_trajectory(scene):
    profile = {
        "name": f"turn-{scene}",
        "sensor": {"plugin": "sim", "scene": scene, "trajectory": "turn", "seed": 0},
        "estimators": [{"plugin": "dense-odometry"}],
        "scene": [
            {"plugin": "manhattan-floor"},
            {"plugin": "free-space", "max_range_m": 4.5},
            {"plugin": "guidance", "priority": ["manhattan"]},
        ],
        "run": {"mode": "offline"},
    }
    result = run_profile(profile, out_dir=None)
    assert result.exit_code == 0 and not result.report["errors"]
    assert result.report["frames"] > 200  # the whole walk, turn included
    guidance = result.report["plugins"]["guidance"]
    assert guidance["manhattan_changes"] == 1, guidance
