"""The ``openni2`` sensor against the real OpenNI2 runtime (Debian libopenni2-0) and its Dummy
device (320×240 depth and RGB at 30 Hz, synthetic frames through the real driver stack)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from openni import openni2

from navaid import RunContext, SensorError
from navaid.testing import run_profile
from navaid_plugins.openni2 import OpenNI2Config, OpenNI2Sensor, choose_mode

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "profiles" / "openni2-dummy.yaml"
NAVAID = Path(sys.executable).with_name("navaid")


def open_dummy(**config) -> OpenNI2Sensor:
    sensor = OpenNI2Sensor(OpenNI2Config(uri="Dummy", width=320, height=240, **config), RunContext())
    sensor.open()
    return sensor


def mode(w: int, h: int, fps: int, fmt=openni2.PIXEL_FORMAT_DEPTH_1_MM):
    return openni2.VideoMode(pixelFormat=fmt, resolutionX=w, resolutionY=h, fps=fps)


def test_choose_mode_picks_the_nearest_supported_one():
    modes = [mode(320, 240, 30), mode(640, 480, 30), mode(640, 480, 60), mode(1280, 1024, 30),
             mode(640, 480, 30, openni2.PIXEL_FORMAT_SHIFT_9_2)]
    formats = (openni2.PIXEL_FORMAT_DEPTH_1_MM,)
    pick = lambda w, h, f: (lambda m: (m.resolutionX, m.resolutionY, m.fps))(choose_mode(modes, formats, w, h, f))  # noqa: E731
    assert pick(640, 480, 30) == (640, 480, 30)
    assert pick(800, 600, 30) == (640, 480, 30)
    assert pick(640, 480, 50) == (640, 480, 60)
    assert pick(1280, 960, 25) == (1280, 1024, 30)
    assert pick(160, 120, 30) == (320, 240, 30)
    assert choose_mode(modes, (openni2.PIXEL_FORMAT_RGB888,), 640, 480, 30) is None


def test_dummy_frames():
    sensor = open_dummy()
    try:
        frames = [sensor.read() for _ in range(10)]
    finally:
        sensor.close()
    for k, frame in enumerate(frames):
        assert frame.index == k
        assert frame.depth.shape == (240, 320) and frame.depth.dtype == np.float32
        assert frame.color.shape == (240, 320, 3) and frame.color.dtype == np.uint8
        mm = frame.depth * 1000
        np.testing.assert_allclose(mm, np.round(mm), atol=1e-3)  # DEPTH_1_MM → metres
        assert 0 <= frame.depth.min() and frame.depth.max() <= 10 and (frame.depth > 0).any()
    stamps = np.array([f.timestamp for f in frames])
    assert (np.diff(stamps) > 0).all()
    assert np.median(np.diff(stamps)) == pytest.approx(1 / 30, abs=2e-3)  # device clock µs → s
    intr = frames[0].intrinsics  # the Dummy reports no FOV: the Xtion's, scaled to 320×240
    assert (intr.width, intr.height, intr.cx, intr.cy) == (320, 240, 160.0, 120.0)
    assert intr.fx == pytest.approx(285.2, abs=0.5) and intr.fy == pytest.approx(285.6, abs=0.5)
    stats = sensor.stats()
    assert stats["modes"] == {"depth": "320×240 @ 30 Hz", "color": "320×240 @ 30 Hz"}
    assert any("registration" in u for u in stats["unsupported"])


def test_missing_mode_falls_back_with_a_warning(caplog):
    sensor = OpenNI2Sensor(OpenNI2Config(uri="Dummy"), RunContext())  # 640×480 requested
    with caplog.at_level("WARNING"):
        sensor.open()
    try:
        assert sensor.read().depth.shape == (240, 320)
    finally:
        sensor.close()
    assert "no depth mode 640×480 @ 30 Hz" in caplog.text and "using 320×240 @ 30 Hz" in caplog.text


def test_missing_mode_is_an_error_when_strict():
    sensor = OpenNI2Sensor(OpenNI2Config(uri="Dummy", strict=True), RunContext())
    with pytest.raises(SensorError, match=r"'Dummy' has no depth mode 640×480 @ 30 Hz; supported: 320×240 @ 30 Hz"):
        sensor.open()
    sensor.close()


def test_no_device_names_the_uri():
    for uri, message in [
        ("any", "no OpenNI2 device found (uri: any)"),
        ("1d27/0601@9/9", "cannot open OpenNI2 device '1d27/0601@9/9'"),
        ("/nonexistent/take.oni", "OpenNI2 recording /nonexistent/take.oni does not exist"),
    ]:
        sensor = OpenNI2Sensor(OpenNI2Config(uri=uri), RunContext())
        with pytest.raises(SensorError) as err:
            sensor.open()
        assert message in str(err.value)
        sensor.close()


ROUND_TRIP = Path(__file__).with_name("oni_round_trip.py")


def oni_round_trip(path: Path, frames: int, timeout_s: float) -> dict:
    """Record ``frames`` Dummy frames into ``path`` and play them back (oni_round_trip.py, in a
    subprocess with a timeout: OpenNI2's runtime has hung a test process in rare runs)."""
    try:
        proc = subprocess.run(
            [sys.executable, str(ROUND_TRIP), str(path), str(frames), str(timeout_s)],
            capture_output=True, text=True, timeout=120,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("the OpenNI2 record/playback subprocess hung for 120 s")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.xfail(
    strict=True,
    reason="Debian's OniFile driver drops every frame of a recording made from the Dummy device: "
    "the Dummy streams lack the CROPPING property, so the recording has none, and "
    "PlayerStream::OnNewDataCallback returns early when getProperty(CROPPING) fails (later "
    "upstream OniFile, e.g. OpenNI/OpenNI2 PlayerStream.cpp at commit 6478002f, treats it as "
    "cropping off)",
)
def test_oni_round_trip_is_bit_exact(tmp_path):
    result = oni_round_trip(tmp_path / "dummy.oni", 30, 2.0)
    assert result["recorded"] == 30 and result["bytes"] > 1_000_000
    assert result["error"] == ""
    assert result["played"] >= 30 and result["in_order"]
    assert result["matched"] >= 25 and result["bit_exact"]


def test_a_recording_that_delivers_nothing_is_a_sensor_error(tmp_path):
    """Also the unplugged-mid-run path: no frame for ``timeout_s`` → SensorError naming the URI
    (instead of blocking forever); the recording itself was written."""
    path = tmp_path / "dummy.oni"
    result = oni_round_trip(path, 10, 1.0)
    assert result["recorded"] == 10 and result["bytes"] > 100_000
    assert result["played"] == 0
    assert result["error"] == f"OpenNI2 device {str(path)!r}: no depth frame for 1 s (unplugged, or a recording that delivers no frames)"


def test_a_lost_device_ends_the_run_cleanly(tmp_path):
    """Through `navaid run`: the sensor error ends the run with exit status 1, one error line, no
    traceback, report.json written."""
    path = tmp_path / "dummy.oni"
    oni_round_trip(path, 10, 0.5)
    profile = tmp_path / "oni.yaml"
    profile.write_text(f"name: oni\nsensor: {{plugin: openni2, uri: '{path}', timeout_s: 1.0}}\n")
    try:
        proc = subprocess.run(
            [str(NAVAID), "run", str(profile), "--out", str(tmp_path / "run"), "--no-progress"],
            capture_output=True, text=True, timeout=120,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("the OpenNI2 playback run hung for 120 s")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    message = f"OpenNI2 device {str(path)!r}: no depth frame for 1 s (unplugged, or a recording that delivers no frames)"
    assert f"error: the sensor failed: {message}" in proc.stderr.splitlines()
    assert json.loads((tmp_path / "run" / "report.json").read_text())["sensor_error"] == message


@pytest.mark.slow
def test_realtime_bar_300_frames(tmp_path):
    """The issue's bar: Dummy 320×240 @ 30, realtime, 300 frames: ≥ 28.5 fps delivered, 0 errors.
    (The Dummy device paces itself with sleeps, so a loaded machine delivers a little less.)"""
    result = run_profile(PROFILE, out_dir=tmp_path / "run", max_frames=300)
    report = result.report
    assert result.exit_code == 0 and report["mode"] == "realtime"
    assert report["frames"] == 300 and not report["errors"] and report["sensor_error"] is None
    assert report["fps"] >= 28.5


def test_navaid_record_with_the_dummy_device(tmp_path):
    """`navaid record` writes the Dummy's frames into MCAP; the recording sensor replays them
    (offline: every frame goes to the recorder)."""
    out = tmp_path / "dummy.mcap"
    proc = subprocess.run(
        [str(NAVAID), "record", str(PROFILE), "--out", str(out), "--max-frames", "15", "--set", "run.mode=offline"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    result = run_profile({"name": "replay", "sensor": {"plugin": "recording", "path": str(out)}}, out_dir=tmp_path / "run")
    assert result.exit_code == 0 and result.frames == 15
