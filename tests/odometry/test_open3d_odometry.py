"""open3d-odometry, the baseline: runs with each of Open3D's three methods."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import RunContext, State
from navaid.metrics.trajectory import evaluate
from navaid.testing import run_profile
from navaid.tum import read_trajectory
from navaid_plugins.dense_odometry.solver import se3_exp
from navaid_plugins.open3d_odometry import Open3dOdometry

from .rendered_scene import QVGA, pose_error, rendered_frame

METHODS = ["Hybrid", "Intensity", "PointToPlane"]


@pytest.fixture(scope="module")
def pair():
    T = se3_exp(np.array([0.01, -0.005, 0.01, np.radians(0.8), np.radians(-1.0), np.radians(0.5)]))
    return rendered_frame(0, np.eye(4), QVGA), rendered_frame(1, T, QVGA), T


@pytest.mark.parametrize("method", METHODS)
def test_open3d_recovers_a_rendered_motion(pair, method):
    first, second, T_true = pair
    plugin = Open3dOdometry(Open3dOdometry.Config(method=method), RunContext())
    plugin.open()
    out0 = plugin.process(State(first))
    np.testing.assert_allclose(out0["pose"], np.eye(4))
    out = plugin.process(State(second))
    assert out["tracking"].ok and out["tracking"].inlier_ratio > 0.05  # Open3D's fitness; the room's far wall is beyond depth_max
    dt, dr = pose_error(out["pose"], T_true)
    assert dt < 0.01 and dr < 0.3, f"{method}: {dt * 1e3:.2f} mm, {dr:.3f} deg"  # measured ≤ 6.8 mm, 0.16 deg
    info = out["pose_information"]
    assert info.shape == (6, 6) and np.all(np.linalg.eigvalsh(info) > 0)
    assert plugin.finish()["tracking_losses"] == 0


@pytest.mark.shared_data
@pytest.mark.parametrize("tum", ["tum_fr1_desk_9f"], indirect=True)
@pytest.mark.parametrize("method", METHODS)
def test_open3d_on_tum_desk(tum, tmp_path, method):
    profile = {"name": "o3d", "sensor": {"plugin": "recording", "path": str(tum)}, "estimators": [{"plugin": "open3d-odometry", "method": method}]}
    result = run_profile(profile, out_dir=tmp_path)
    assert result.frames == 9 and not result.report["errors"]
    metrics = evaluate(read_trajectory(tmp_path / "trajectory.tum"), read_trajectory(tmp_path / "groundtruth.tum"))
    assert metrics.matched_poses == 9
    assert metrics.ate_rmse_m < 0.01  # measured 1.7–5.9 mm over the three methods
    assert result.report["plugins"]["open3d-odometry"]["method"] == method
