"""`navaid record`, `navaid convert`, and replay through `navaid run`: of a synthetic TUM folder,
of the bundled recording and of ../shared/data/tum_fr1_rpy."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navaid.recording import RecordingReader
from navaid_plugins.recording import RecordingSensor
from tests.conftest import ROOT, run_navaid, shared_data

from .synthetic import regular_tum_folder

BUNDLED = ROOT / "recordings" / "tum_fr1_rpy.mcap"


def sensor_only_profile(path, sensor_path) -> str:
    path.write_text(f"name: replay\nsensor: {{plugin: recording, path: {json.dumps(str(sensor_path))}}}\n")
    return str(path)


def run_files(out):
    report = json.loads((out / "report.json").read_text())
    states = [json.loads(line) for line in (out / "state.jsonl").read_text().splitlines()]
    return report, states


def read_frames(path):
    sensor = RecordingSensor(RecordingSensor.Config(path=str(path)))
    frames = list(iter(sensor.read, None))
    sensor.close()
    return frames


def test_record_a_tum_folder_then_replay_it(tmp_path):
    folder = regular_tum_folder(tmp_path / "rgbd_dataset_freiburg1_synth", frames=5)
    profile = sensor_only_profile(tmp_path / "p.yaml", folder)
    recording = tmp_path / "new" / "r.mcap"  # its folder is created
    done = run_navaid("record", profile, "--out", str(recording), "--max-frames", "4")
    assert done.returncode == 0, done.stderr
    assert "recorded 4 frames" in done.stderr
    reader = RecordingReader(recording)
    assert reader.profile["name"] == "replay" and reader.profile["sensor"]["plugin"] == "recording"
    assert reader.streams == ("color", "depth", "imu", "ground_truth_pose") and reader.expected_frames == 4
    reader.close()
    originals, replayed = read_frames(folder)[:4], read_frames(recording)
    for a, b in zip(originals, replayed, strict=True):
        assert b.timestamp == a.timestamp
        np.testing.assert_array_equal(b.color, a.color)
        np.testing.assert_array_equal(b.depth.view(np.uint32), a.depth.view(np.uint32))
        np.testing.assert_array_equal(b.ground_truth_pose, a.ground_truth_pose)
        assert b.imu == a.imu
    out = tmp_path / "run"
    done = run_navaid("run", profile, "--recording", str(recording), "--out", str(out))
    assert done.returncode == 0, done.stderr
    report, states = run_files(out)
    assert report["frames"] == 4 and report["sensor"]["format"] == "mcap" and report["sensor"]["corrupt_frames"] == 0
    assert [s["timestamp"] for s in states] == [f.timestamp for f in originals]
    assert (out / "groundtruth.tum").is_file()


def test_convert_with_start_max_frames_and_jpeg(tmp_path):
    folder = regular_tum_folder(tmp_path / "fr1_synth", frames=6)
    done = run_navaid("convert", str(folder), str(tmp_path / "c.mcap"), "--start", "2", "--max-frames", "3", "--color-format", "jpeg")
    assert done.returncode == 0, done.stderr
    assert "converted 3 frames" in done.stderr
    originals, converted = read_frames(folder)[2:5], read_frames(tmp_path / "c.mcap")
    assert [f.timestamp for f in converted] == [f.timestamp for f in originals]
    for a, b in zip(originals, converted, strict=True):
        np.testing.assert_array_equal(b.depth.view(np.uint32), a.depth.view(np.uint32))
    reader = RecordingReader(tmp_path / "c.mcap")
    assert reader.profile["sensor"]["start"] == 2
    reader.close()


def test_convert_of_an_unreadable_source_fails_cleanly(tmp_path):
    (tmp_path / "empty").mkdir()
    done = run_navaid("convert", str(tmp_path / "empty"), str(tmp_path / "x.mcap"))
    assert done.returncode == 1 and "not a recording navaid can read" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "x.mcap").exists()


def test_bundled_recording_replays_through_navaid_run(tmp_path):
    assert BUNDLED.is_file(), "recordings/tum_fr1_rpy.mcap is part of the checkout"
    assert sum(p.stat().st_size for p in BUNDLED.parent.iterdir()) <= 25_000_000
    out = tmp_path / "run"
    done = run_navaid("run", sensor_only_profile(tmp_path / "p.yaml", BUNDLED), "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr
    report, states = run_files(out)
    assert report["frames"] == 150 and report["sensor"]["corrupt_frames"] == 0 and report["sensor"]["lost"] == ""
    assert len(states) == 150 and all("ground_truth_pose" in s for s in states)
    assert states[0]["timestamp"] == 1305031229.528748 and states[-1]["timestamp"] == 1305031234.493831
    assert len((out / "groundtruth.tum").read_text().splitlines()) == 151  # header + 150 poses


def test_bundled_recording_matches_the_tum_folder():
    folder = shared_data("tum_fr1_rpy")
    bundled = RecordingSensor(RecordingSensor.Config(path=str(BUNDLED)))
    source = RecordingSensor(RecordingSensor.Config(path=str(folder)))
    assert bundled.expected_frames() == source.expected_frames() == 150
    for _ in range(15):
        a, b = source.read(), bundled.read()
        assert a.timestamp == b.timestamp
        np.testing.assert_array_equal(b.depth.view(np.uint32), a.depth.view(np.uint32))  # lossless depth
        np.testing.assert_array_equal(b.ground_truth_pose, a.ground_truth_pose)
        assert [s.accel for s in b.imu] == [s.accel for s in a.imu]
        assert np.abs(b.color.astype(int) - a.color).mean() < 5  # JPEG quality 90
    bundled.close()
    source.close()


@pytest.mark.slow
def test_sensor_only_profile_on_tum_fr1_rpy_replays_all_150_frames(tmp_path):
    folder = shared_data("tum_fr1_rpy")
    out = tmp_path / "run"
    profile = sensor_only_profile(tmp_path / "p.yaml", folder)
    done = run_navaid("run", profile, "--out", str(out), "--mode", "offline")
    assert done.returncode == 0, done.stderr
    report, states = run_files(out)
    assert report["frames"] == 150 and report["mode"] == "offline" and report["dropped"] == 0
    assert len((out / "state.jsonl").read_text().splitlines()) == 150
    assert [s["frame"] for s in states] == list(range(150))
    assert report["fps"] > 0 and report["errors"] == []


def _same_data(a, b, where="truth") -> None:
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
    elif isinstance(a, dict):
        assert set(a) == set(b), where
        for key in a:
            _same_data(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):  # tuples come back as lists
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same_data(x, y, f"{where}[{i}]")
    else:
        assert a == b or (a != a and b != b), where


@pytest.mark.slow
def test_record_the_sim_sensor_keeps_its_ground_truth_exactly(tmp_path):
    from navaid.pipeline import Pipeline
    from navaid.profile import load_profile
    from navaid.registry import get_registry

    registry = get_registry()
    if "sim" not in registry.available("sensor"):
        pytest.skip("the sim sensor is not installed")
    profile = ROOT / "profiles" / "sim-replay.yaml"
    done = run_navaid("record", str(profile), "--out", str(tmp_path / "sim.mcap"), "--max-frames", "2")
    assert done.returncode == 0, done.stderr
    sensor = Pipeline.build(load_profile(profile, registry), registry).sensor
    sensor.open()
    replayed = read_frames(tmp_path / "sim.mcap")
    assert len(replayed) == 2
    for frame in replayed:
        original = sensor.read()
        assert frame.timestamp == original.timestamp
        np.testing.assert_array_equal(frame.depth.view(np.uint32), original.depth.view(np.uint32))
        np.testing.assert_array_equal(frame.color, original.color)
        np.testing.assert_array_equal(frame.ground_truth_pose, original.ground_truth_pose)
        _same_data(original.truth, frame.truth)
    sensor.close()


def test_sigint_during_record_leaves_a_finished_recording(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    folder = shared_data("tum_fr1_rpy")
    profile = sensor_only_profile(tmp_path / "p.yaml", folder)
    target = tmp_path / "r.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "navaid.cli", "record", profile, "--out", str(target)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not target.exists() or target.stat().st_size < 1_000_000):
        time.sleep(0.05)  # until a couple of frames are on disk
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    reader = RecordingReader(target)
    frames = list(reader.frames())
    assert 1 <= len(frames) < 150 and reader.lost == "" and reader.corrupt_frames == 0  # summary written
    assert f"recorded {len(frames)} frames" in stderr
    reader.close()
