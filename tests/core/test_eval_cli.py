"""`navaid eval trajectory`: ATE/RPE/FPE of an estimate, and the comparison with a baseline
(the CRC paper's Table I: pose-graph optimisation against dead reckoning)."""

from __future__ import annotations

import json

import numpy as np

from navaid.tum import write_trajectory
from tests.conftest import run_navaid


def _loop(n: int = 400, side: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """A 4 x ``side`` m square walk at 1 m/s, camera frame = body frame, 10 Hz."""
    stamps = np.arange(n) * 0.1
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    perimeter = 4 * side
    for i, t in enumerate(stamps):
        s = (t * perimeter / stamps[-1]) % perimeter
        leg, u = int(s // side), s % side
        corner = [(0, 0), (side, 0), (side, side), (0, side)][leg]
        direction = [(1, 0), (0, 1), (-1, 0), (0, -1)][leg]
        poses[i, 0, 3] = corner[0] + u * direction[0]
        poses[i, 1, 3] = corner[1] + u * direction[1]
        yaw = leg * np.pi / 2
        poses[i, :2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    return stamps, poses


def _drifted(poses: np.ndarray, yaw_per_step: float) -> np.ndarray:
    """Dead reckoning with a constant yaw error per step (what PGO is there to remove)."""
    out = poses.copy()
    drift = np.eye(4)
    for i in range(1, len(poses)):
        step = np.linalg.inv(poses[i - 1]) @ poses[i]
        c, s = np.cos(yaw_per_step), np.sin(yaw_per_step)
        error = np.eye(4)
        error[:2, :2] = [[c, -s], [s, c]]
        drift = drift @ step @ error
        out[i] = drift
    return out


def test_baseline_comparison_reports_both_and_the_reduction(tmp_path):
    stamps, gt = _loop()
    write_trajectory(tmp_path / "gt.tum", stamps, gt)
    write_trajectory(tmp_path / "pgo.tum", stamps, _drifted(gt, 0.0002))
    write_trajectory(tmp_path / "dr.tum", stamps, _drifted(gt, 0.002))
    out = run_navaid("eval", "trajectory", str(tmp_path / "pgo.tum"), str(tmp_path / "gt.tum"),
                     "--baseline", str(tmp_path / "dr.tum"), "--json", "--plot", str(tmp_path / "cmp.png"))
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    est, base, cut = result["estimate"], result["baseline"], result["reduction_percent"]
    assert abs(est["path_length_m"] - 20.0) < 0.2
    # a 10x smaller yaw drift: about 10x smaller final error, i.e. a reduction near 90 %
    assert base["fpe_percent"] > 5 * est["fpe_percent"] > 0
    assert 80.0 < cut["fpe_percent"] < 95.0
    assert cut["ate_rmse_m"] == 100.0 * (base["ate_rmse_m"] - est["ate_rmse_m"]) / base["ate_rmse_m"]
    assert (tmp_path / "cmp.png").stat().st_size > 10_000

    table = run_navaid("eval", "trajectory", str(tmp_path / "pgo.tum"), str(tmp_path / "gt.tum"),
                       "--baseline", str(tmp_path / "dr.tum"))
    assert table.returncode == 0, table.stderr
    header, *rows = table.stdout.splitlines()
    assert header.split() == ["estimate", "baseline", "reduction", "%"]
    fpe_row = next(r for r in rows if r.strip().startswith("fpe_percent")).split()
    assert float(fpe_row[3]) == round(cut["fpe_percent"], 4)


def test_without_baseline_the_json_is_the_metrics(tmp_path):
    stamps, gt = _loop()
    write_trajectory(tmp_path / "gt.tum", stamps, gt)
    out = run_navaid("eval", "trajectory", str(tmp_path / "gt.tum"), str(tmp_path / "gt.tum"), "--json")
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)
    assert metrics["ate_rmse_m"] < 1e-6 and metrics["fpe_percent"] < 1e-4 and metrics["matched_poses"] == 400


def test_a_malformed_file_names_the_line(tmp_path):
    stamps, gt = _loop()
    write_trajectory(tmp_path / "gt.tum", stamps, gt)
    (tmp_path / "bad.tum").write_text("0.0 1 2 3\n")
    out = run_navaid("eval", "trajectory", str(tmp_path / "bad.tum"), str(tmp_path / "gt.tum"))
    assert out.returncode == 1 and "bad.tum:1: expected 8 values" in out.stderr
