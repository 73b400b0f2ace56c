"""Split deployment on loopback: `navaid relay` (cane side) + `remote` sensor/output (backend) give
the same trajectory as a local run, the relay's outputs receive the backend's states, and a dropped
link is reported clearly."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from navaid.tum import read_trajectory
from tests.conftest import ROOT, run_navaid, shared_data
from tests.core.conftest import make_distribution

FRAMES = 12


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _checksum_env(tmp_path) -> dict:
    site = tmp_path / "site"
    make_distribution(site, "navaid-checksum", {"frame-checksum": "tests.remote.checksum_plugin"})
    return {"PYTHONPATH": f"{site}:{ROOT}"}


def _profiles(tmp_path, tum, port):
    local = tmp_path / "local.yaml"
    local.write_text(
        f"name: local\nsensor: {{plugin: recording, path: {tum}}}\n"
        "estimators: [{plugin: open3d-odometry, method: PointToPlane}]\nscene: [{plugin: frame-checksum}]\n"
    )
    cane = tmp_path / "cane.yaml"
    cane.write_text(f"name: cane\nsensor: {{plugin: recording, path: {tum}}}\n")
    backend = tmp_path / "backend.yaml"
    backend.write_text(
        f"name: backend\nsensor: {{plugin: remote, connect: '127.0.0.1:{port}', provides: [color, depth, ground_truth_pose, imu]}}\n"
        "estimators: [{plugin: open3d-odometry, method: PointToPlane}]\nscene: [{plugin: frame-checksum}]\n"
        f"outputs: [{{plugin: remote, connect: '127.0.0.1:{port}'}}]\n"
    )
    return local, cane, backend


def _start_relay(cane, port, tmp_path, mode="offline"):
    proc = subprocess.Popen(
        [sys.executable, "-m", "navaid.cli", "relay", str(cane), "--listen", f"127.0.0.1:{port}", "--mode", mode,
         "--max-frames", str(FRAMES), "--out", str(tmp_path / "relay"), "--accept-timeout", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    line = proc.stdout.readline()
    assert line.startswith("LISTEN "), proc.stderr.read()
    return proc


def test_relay_round_trip_gives_the_local_trajectory(tmp_path):
    tum = shared_data("tum_fr1_rpy")
    port = _free_port()
    local, cane, backend = _profiles(tmp_path, tum, port)
    env = _checksum_env(tmp_path)
    out = run_navaid("run", str(local), "--out", str(tmp_path / "local"), "--max-frames", str(FRAMES), env=env)
    assert out.returncode == 0, out.stderr

    relay = _start_relay(cane, port, tmp_path)
    out = run_navaid("run", str(backend), "--out", str(tmp_path / "backend"), "--mode", "offline", timeout=300, env=env)
    _, relay_err = relay.communicate(timeout=60)
    assert out.returncode == 0, out.stderr
    assert relay.returncode == 0, relay_err

    t_local, p_local = read_trajectory(tmp_path / "local" / "trajectory.tum")
    t_split, p_split = read_trajectory(tmp_path / "backend" / "trajectory.tum")
    assert len(t_local) == len(t_split) == FRAMES
    np.testing.assert_array_equal(t_local, t_split)
    # Open3D's odometry is not bit-reproducible run to run (parallel reductions: ~1e-5 m between
    # two local runs), so the trajectories agree to 1 mm; the frames themselves arrive bit-exact:
    np.testing.assert_allclose(p_split, p_local, atol=1e-3)

    def checksums(run):
        rows = (tmp_path / run / "state.jsonl").read_text().splitlines()
        return [json.loads(r)["checksum.crc32"] for r in rows]

    assert checksums("local") == checksums("backend")

    report = json.loads((tmp_path / "relay" / "report.json").read_text())
    assert report["frames_sent"] == FRAMES and report["states_received"] == FRAMES
    rt = report["latency_ms"]["link_round_trip"]
    assert rt["n"] == FRAMES and 0 < rt["p50"] < 5000
    assert "round trip p50" in relay_err


def test_backend_reports_a_relay_that_is_not_there():
    port = _free_port()
    profile = (
        f"name: b\nsensor: {{plugin: remote, connect: '127.0.0.1:{port}', connect_timeout_s: 1}}\n"
    )
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "b.yaml"
        p.write_text(profile)
        out = run_navaid("run", str(p), "--out", str(Path(tmp) / "o"))
    assert out.returncode == 1
    assert f"no relay answers at 127.0.0.1:{port}" in out.stderr
    assert "Traceback" not in out.stderr


def test_link_drop_ends_backend_with_a_clear_error(tmp_path):
    tum = shared_data("tum_fr1_rpy")
    port = _free_port()
    cane = tmp_path / "slow-cane.yaml"
    cane.write_text(f"name: cane\nsensor: {{plugin: recording, path: {tum}}}\nrun: {{rate: 0.2}}\n")
    backend = tmp_path / "backend2.yaml"
    backend.write_text(
        f"name: backend\nsensor: {{plugin: remote, connect: '127.0.0.1:{port}', reconnect_s: 1}}\n"
        f"outputs: [{{plugin: remote, connect: '127.0.0.1:{port}'}}]\nrun: {{mode: realtime}}\n"
    )
    relay = subprocess.Popen(
        [sys.executable, "-m", "navaid.cli", "relay", str(cane), "--listen", f"127.0.0.1:{port}", "--mode", "realtime", "--accept-timeout", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert relay.stdout.readline().startswith("LISTEN ")
    backend_proc = subprocess.Popen(
        [sys.executable, "-m", "navaid.cli", "run", str(backend), "--out", str(tmp_path / "b")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    state = tmp_path / "b" / "state.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (state.exists() and state.stat().st_size > 0):
        time.sleep(0.1)
    relay.kill()  # the cane side vanishes mid-run
    _, err = backend_proc.communicate(timeout=60)
    assert backend_proc.returncode == 1, err
    assert "link to the relay at 127.0.0.1" in err and "lost" in err
    report = json.loads((tmp_path / "b" / "report.json").read_text())
    assert report["frames"] > 0 and "lost" in report["sensor_error"]
