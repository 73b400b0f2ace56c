"""The ``openni2`` sensor against the real OpenNI2 runtime (Debian libopenni2-0) and its Dummy
device (320×240 depth and RGB at 30 Hz, synthetic frames through the real driver stack)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from openni import openni2

from navaid import RunContext, SensorError
from navaid.testing import run_profile
from navaid_plugins.openni2 import (
    OpenNI2Config, OpenNI2Sensor, _oni_records, add_cropping_records, choose_mode, oni_streams_without_cropping, record_oni,
)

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


def oni_round_trip(path: Path, frames: int, timeout_s: float, raw: bool = False) -> dict:
    """Record ``frames`` Dummy frames into ``path`` and play them back (oni_round_trip.py, in a
    subprocess with a timeout: OpenNI2's runtime has hung a test process in rare runs)."""
    try:
        proc = subprocess.run(
            [sys.executable, str(ROUND_TRIP), str(path), str(frames), str(timeout_s)] + (["raw"] if raw else []),
            capture_output=True, text=True, timeout=120,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("the OpenNI2 record/playback subprocess hung for 120 s")
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def navaid(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    try:
        return subprocess.run([str(NAVAID), *map(str, args)], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"navaid {' '.join(map(str, args))} hung for {timeout:g} s")


def test_oni_round_trip_is_bit_exact(tmp_path):
    """The issue's bar: record the Dummy device with OpenNI2's Recorder (plus the xnCropping
    records its streams lack), play the file back through the plugin with OpenNI2's own player:
    every frame in order, depth bit-exact."""
    result = oni_round_trip(tmp_path / "dummy.oni", 30, 2.0)
    assert result["recorded"] == 30 and result["added"] == 2 and result["error"] == ""
    # every frame of the file played, none skipped, in order (the Dummy stamps frames 33 ms apart)
    assert result["played"] == result["file_frames"] >= 25 and result["missed"] == 0
    assert result["steps_us"] == [33000]
    # the Recorder stores time from its first frame, a live frame of the device
    assert result["offset_us"] is not None and result["offset_us"] % 33000 == 0
    # every frame read live within the recording is in it, bit-exact
    assert result["matched"] == result["live_in_span"] >= 25 and result["bit_exact"]
    assert result["color_frames"] == result["played"]


def test_added_cropping_records_keep_every_file_offset_right(tmp_path):
    """After the fix-up every offset the file holds (undo positions, NODE_ADDED's seek-table
    offset, the seek tables' frame offsets) points at a record of the kind and node it names;
    the Recorder's trailing zero bytes are gone; a second fix-up adds nothing."""
    raw, fixed = tmp_path / "raw.oni", tmp_path / "fixed.oni"
    assert oni_round_trip(raw, 10, 1.0, raw=True)["recorded"] == 10
    assert oni_streams_without_cropping(raw) == {1: "Depth", 2: "Image"}
    assert add_cropping_records(raw, fixed) == 2
    assert oni_streams_without_cropping(fixed) == {} and add_cropping_records(fixed) == 0
    with open(fixed, "rb") as f:
        records = list(_oni_records(f))
        at = {r.pos: r for r in records}
        assert fixed.stat().st_size == records[-1].end
        frames = {r.pos for r in records if r.type == 0x0A}
        for r in records:
            if r.undo:
                previous = at[r.undo]
                if r.type == 0x07:  # NODE_REMOVED points at its NODE_ADDED
                    assert (previous.type, previous.node) == (0x0D, r.node)
                else:  # the previous record of the same stream or property
                    assert (previous.type, previous.node, previous.name) == (r.type, r.node, r.name)
            if r.type == 0x0D:
                f.seek(r.pos + r.fields_size - 8)
                table = at[struct.unpack("<Q", f.read(8))[0]]
                assert (table.type, table.node) == (0x0E, r.node)
            if r.type == 0x0E:
                f.seek(r.pos + r.fields_size)
                entries = f.read(r.payload_size)
                offsets = [struct.unpack_from("<QIQ", entries, k)[2] for k in range(20, len(entries), 20)]
                assert offsets and set(offsets) <= frames and all(at[o].node == r.node for o in offsets)
        # the same records, in the same order, with the cropping records after each NODE_ADDED
        with open(raw, "rb") as g:
            before = [(r.type, r.node, r.name) for r in _oni_records(g)]
    after = [(r.type, r.node, r.name) for r in records]
    assert [x for x in after if x[2] != "xnCropping"] == before
    assert [after[i - 1][0] for i, x in enumerate(after) if x[2] == "xnCropping"] == [0x0D, 0x0D]


def test_a_recording_without_cropping_is_refused_then_fixed(tmp_path):
    """The Recorder's own file of the Dummy device: `navaid run` ends at once with exit status 1,
    one line naming the file and the fix, no traceback, report.json written; after `navaid
    openni2 fix-oni` the same run plays it."""
    path = tmp_path / "dummy.oni"
    result = oni_round_trip(path, 10, 1.0, raw=True)
    message = (
        f"OpenNI2 recording {path}: its Depth and Image stream(s) have no xnCropping record, and OpenNI2 "
        f"2.2.0.33's player drops every frame of such a stream; `navaid openni2 fix-oni {path}` adds the record"
    )
    assert result["played"] == 0 and result["error"] == message
    profile = tmp_path / "oni.yaml"
    profile.write_text(f"name: oni\nsensor: {{plugin: openni2, uri: '{path}', timeout_s: 1.0}}\nrun: {{mode: offline}}\n")
    proc = navaid("run", profile, "--out", tmp_path / "run", "--no-progress")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert f"error: the sensor failed: {message}" in proc.stderr.splitlines()
    assert json.loads((tmp_path / "run" / "report.json").read_text())["sensor_error"] == message

    proc = navaid("openni2", "fix-oni", path)
    assert proc.returncode == 0 and proc.stdout.strip() == f"{path}: 2 xnCropping record(s) added"
    proc = navaid("run", profile, "--out", tmp_path / "run2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "run2" / "report.json").read_text())
    assert 9 <= report["frames"] <= 11 and report["sensor_error"] is None


def test_a_device_that_stops_delivering_is_a_sensor_error():
    """The unplugged-mid-run path: no frame for ``timeout_s`` → SensorError naming the URI
    (instead of blocking forever)."""
    sensor = open_dummy(color=False, timeout_s=0.5)
    try:
        sensor.read()
        sensor._depth.stop()  # the device stops delivering
        with pytest.raises(SensorError) as err:
            sensor.read()
    finally:
        sensor.close()
    assert str(err.value) == "OpenNI2 device 'Dummy': no depth frame for 0.5 s (unplugged, or a recording that delivers no frames)"


def test_record_oni_to_an_unwritable_path_is_a_sensor_error(tmp_path):
    with pytest.raises(SensorError, match=r"cannot write the recording .*/missing/take.oni: No such file or directory"):
        record_oni("Dummy", tmp_path / "missing" / "take.oni", 3)


def test_navaid_openni2_record(tmp_path):
    """`navaid openni2 record` writes an .oni file that the `openni2` sensor plays."""
    out = tmp_path / "dummy.oni"
    proc = navaid("openni2", "record", "--uri", "Dummy", "--out", out, "--max-frames", 15, "--width", 320, "--height", 240)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"recorded 15 frames of Dummy into {out} (2 xnCropping record(s) added)"
    profile = tmp_path / "oni.yaml"
    profile.write_text(f"name: oni\nsensor: {{plugin: openni2, uri: '{out}'}}\nrun: {{mode: offline}}\n")
    proc = navaid("run", profile, "--out", tmp_path / "run", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert 14 <= report["frames"] <= 16 and report["sensor"]["device"] == "PrimeSense, Ltd. oni File"


@pytest.mark.slow
def test_realtime_bar_300_frames(tmp_path):
    """The issue's bar: Dummy 320×240 @ 30, realtime, 300 frames: ≥ 28.5 fps delivered, 0 errors.
    The Dummy device paces itself: 33 ms of sleep after each frame (at most 30.3 fps), so a loaded
    machine, which wakes its thread late, gets a little less; the plugin misses none of its frames."""
    result = run_profile(PROFILE, out_dir=tmp_path / "run", max_frames=300)
    report = result.report
    assert result.exit_code == 0 and report["mode"] == "realtime"
    assert report["frames"] == 300 and not report["errors"] and report["sensor_error"] is None
    assert report["sensor"]["missed_frames"] == 0  # every frame the device delivered was read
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
