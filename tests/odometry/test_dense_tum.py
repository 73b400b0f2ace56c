"""dense-odometry on real TUM RGB-D frames (../shared/data), through the whole pipeline.

The accuracy bounds are the figures measured with the default configuration (offline runs are
deterministic), rounded up in their last digit: they guard against regressions, they are not the
issue's targets (see benchmarks/odometry.py and docs/dense-odometry.md for those).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from navaid import RunContext, State
from navaid.metrics.trajectory import evaluate
from navaid.testing import run_profile
from navaid.tum import read_trajectory
from navaid_plugins.dense_odometry.plugin import DenseOdometry
from navaid_plugins.recording import RecordingConfig
from navaid_plugins.recording.tum import TumSource

pytestmark = pytest.mark.shared_data

#: measured on tum_fr1_rpy (150 frames) with the defaults: ATE 0.02127 m, RPE 0.03319 m/s, 2.256 deg/s
#: (with Student-t ν = 5 and the former iteration schedule: 0.0268 m, 0.0354 m/s, 2.206 deg/s; ν = 2
#: trades 0.05 deg/s of rotation for 20 % of ATE, see docs/dense-odometry.md)
ATE_M, RPE_M_S, RPE_DEG_S = 0.0213, 0.0332, 2.26
#: measured on tum_fr1_desk_9f: ATE 0.00381 m
DESK_ATE_M = 0.0039
#: after a blank frame the poses stay within this of the clean run's (measured ≤ 1.53 mm, ≤ 0.073 deg
#: over frames 5–8; ≤ 1.23 mm, ≤ 0.044 deg with ν = 5): the two runs track frame 5 against different
#: keyframes, and the difference is path dependence of the same size as the per-frame error, not a jump
JUMP_M, JUMP_DEG = 0.0016, 0.075


def _run(path, out, **config):
    profile = {"name": "dense", "sensor": {"plugin": "recording", "path": str(path)}, "estimators": [{"plugin": "dense-odometry", **config}]}
    result = run_profile(profile, out_dir=out)
    assert not result.report["errors"], result.report["errors"][:3]
    metrics = evaluate(read_trajectory(out / "trajectory.tum"), read_trajectory(out / "groundtruth.tum"))
    return result, metrics


@pytest.mark.slow
@pytest.mark.parametrize("tum", ["tum_fr1_rpy"], indirect=True)
def test_fr1_rpy_accuracy(tum, tmp_path):
    result, m = _run(tum, tmp_path)
    assert result.frames == 150 and m.matched_poses == 150
    assert m.rpe_rot_deg_s <= RPE_DEG_S
    assert m.rpe_trans_m_s <= RPE_M_S
    assert m.ate_rmse_m <= ATE_M
    report = json.loads((tmp_path / "report.json").read_text())["plugins"]["dense-odometry"]
    assert report["tracking_losses"] == {} and report["lost_frames"] == []
    assert 1 < report["keyframes"] < 150


@pytest.mark.parametrize("tum", ["tum_fr1_desk_9f"], indirect=True)
def test_fr1_desk_accuracy(tum, tmp_path):
    result, m = _run(tum, tmp_path)
    assert result.frames == 9 and m.matched_poses == 9
    assert m.ate_rmse_m <= DESK_ATE_M


def _poses(frames):
    context = RunContext()
    plugin = DenseOdometry(DenseOdometry.Config(), context)
    plugin.open()
    return [plugin.process(State(f))["pose"] for f in frames], context.report


@pytest.mark.parametrize("tum", ["tum_fr1_desk_9f"], indirect=True)
def test_blank_frame_in_real_data_is_a_loss_without_jump(tum):
    """Frame 4 of fr1/desk blanked (no colour, no depth): the loss is reported, and the later
    frames are tracked again, where the run without the blank frame puts them."""
    frames = list(TumSource(tum, RecordingConfig(path=str(tum))))
    clean, _ = _poses(frames)
    frames[4].depth = np.zeros_like(frames[4].depth)
    frames[4].color = np.zeros_like(frames[4].color)
    spoilt, report = _poses(frames)
    assert report["lost_frames"] == [4]
    assert report["tracking_losses"] == {"no-data": 1}
    for k in range(5, len(frames)):
        E = np.linalg.inv(clean[k]) @ spoilt[k]
        assert np.linalg.norm(E[:3, 3]) < JUMP_M, k
        assert np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1))) < JUMP_DEG, k


@pytest.mark.parametrize("tum", ["sr4000_vcu_samples/slam_matlab_VRO_Translation/Y1"], indirect=True)
def test_real_sr4000_tof_frames(tum, tmp_path):
    """176×144 SwissRanger frames (amplitude as intensity, no colour) are tracked without loss.
    The four frames of a group are 32 ms apart (no ground truth): measured motion ≤ 2.5 mm, 0.03 deg."""
    profile = {"name": "tof", "sensor": {"plugin": "recording", "path": str(tum)}, "estimators": [{"plugin": "dense-odometry"}]}
    result = run_profile(profile, out_dir=tmp_path)
    assert result.frames == 4 and not result.report["errors"]
    assert result.report["plugins"]["dense-odometry"]["tracking_losses"] == {}
    _, poses = read_trajectory(tmp_path / "trajectory.tum")
    for T in poses:
        assert np.linalg.norm(T[:3, 3]) < 0.01
        assert np.degrees(np.arccos(np.clip((np.trace(T[:3, :3]) - 1) / 2, -1, 1))) < 0.5
