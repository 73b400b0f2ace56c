"""The ``vro-ficp`` plugin on real data: TUM fr1/rpy (RGB-D) and the VCU SR4000 frames (ToF).

Both need ``../shared/data`` beside the checkout; they skip when it is absent.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from navaid import RunContext, State
from navaid.metrics.trajectory import rpe
from navaid.testing import run_profile
from navaid.tum import read_trajectory
from navaid_plugins.vro_ficp import VroFicpEstimator
from navaid_plugins.vro_ficp.geometry import rotation_angle

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
TUM = DATA / "tum_fr1_rpy"
SR4000 = DATA / "sr4000_vcu_samples" / "slam_matlab_VRO_Translation"


@pytest.mark.slow
@pytest.mark.skipif(not TUM.exists(), reason=f"{TUM} is absent (real TUM data lives in ../shared/data)")
def test_tum_fr1_rpy_accuracy(tmp_path):
    profile = {"name": "vro-tum", "sensor": {"plugin": "recording", "path": str(TUM)}, "estimators": [{"plugin": "vro-ficp"}]}
    result = run_profile(profile, out_dir=tmp_path)
    assert result.exit_code == 0 and result.frames == 150
    assert not result.report["errors"]
    gt = read_trajectory(tmp_path / "groundtruth.tum")
    pgo = read_trajectory(tmp_path / "trajectory.tum")  # the batch-optimised trajectory
    dr = read_trajectory(tmp_path / "trajectory_dead_reckoning.tum")
    assert len(pgo[0]) == len(dr[0]) == 150
    pgo_t, pgo_r, _ = rpe(pgo, gt)
    dr_t, dr_r, _ = rpe(dr, gt)
    # measured (seed 0): PGO 0.0494 m/s, 2.29 deg/s; DR 0.0535 m/s, 2.33 deg/s
    assert pgo_t <= 0.05 and pgo_r <= 3.0
    assert pgo_t <= dr_t and pgo_r <= dr_r  # PGO never worse than dead reckoning
    section = result.report["plugins"]["vro-ficp"]
    assert section["graph_error_optimised"] < section["graph_error_dead_reckoning"]
    assert section["keyframe_edges"] > 0


@pytest.mark.skipif(not SR4000.exists(), reason=f"{SR4000} is absent (VCU SR4000 frames live in ../shared/data)")
@pytest.mark.parametrize("group", ["Y1", "Y2", "Y3", "Y4"])
def test_sr4000_static_groups_do_not_move(group):
    """Four frames ~32 ms apart from a static SR4000: every frame-to-frame motion is noise."""
    from navaid_plugins.recording import RecordingSensor

    sensor = RecordingSensor(RecordingSensor.Config(path=str(SR4000 / group)))
    sensor.open()
    est = VroFicpEstimator(VroFicpEstimator.Config(), RunContext())
    est.open()
    poses, tracking = [], []
    while (frame := sensor.read()) is not None:
        assert frame.points is not None and frame.points.shape == (144, 176, 3)
        out = est.process(State(frame))
        poses.append(out["pose"])
        tracking.append(out["tracking"])
    sensor.close()
    assert len(poses) == 4
    assert all(t.ok for t in tracking)
    for a, b in zip(poses, poses[1:]):
        d = np.linalg.inv(a) @ b
        # measured: at most 1.0 cm and 0.25° (bar: 1.5 cm, 0.5°)
        assert np.linalg.norm(d[:3, 3]) <= 0.015
        assert np.degrees(rotation_angle(d[:3, :3])) <= 0.5
    poses_final = est.finish()["poses"]
    assert sorted(poses_final) == [0, 1, 2, 3]


@pytest.mark.slow
def test_sim_tof_loop_final_position_error(tmp_path):
    """A looped walk (15 m) through the sim's feature-rich doorway scene with an SR4000-like
    camera at cane height: the PGO loop closes within 1.5 % of its length, and closer than dead
    reckoning's (measured: PGO 0.37 %, DR 0.42 %)."""
    from navaid.metrics.trajectory import fpe

    profile = {
        "name": "vro-sim-loop",
        "sensor": {"plugin": "sim", "scene": "doorway", "trajectory": "loop", "mode": "tof", "camera_height": 0.8, "pitch_deg": 20.0},
        "estimators": [{"plugin": "vro-ficp"}],
    }
    result = run_profile(profile, out_dir=tmp_path)
    assert result.exit_code == 0 and not result.report["errors"]
    gt = read_trajectory(tmp_path / "groundtruth.tum")
    pgo = read_trajectory(tmp_path / "trajectory.tum")
    dr = read_trajectory(tmp_path / "trajectory_dead_reckoning.tum")
    fpe_pgo, fpe_dr = fpe(pgo, gt), fpe(dr, gt)
    print(f"FPE PGO {fpe_pgo:.2f} %, DR {fpe_dr:.2f} %")
    assert fpe_pgo <= 1.5
    assert fpe_pgo < fpe_dr
    # the same figures through `navaid vro table1`
    from click.testing import CliRunner

    from navaid_plugins.vro_ficp.table import vro_group

    out = CliRunner().invoke(vro_group, ["table1", "--rich", str(tmp_path), "--json"])
    assert out.exit_code == 0, out.output
    table = json.loads(out.output)
    assert table["loops"][0]["fpe_pgo"] == pytest.approx(fpe_pgo)
    assert table["groups"]["I"]["mean_er"] == pytest.approx(fpe_dr - fpe_pgo)
