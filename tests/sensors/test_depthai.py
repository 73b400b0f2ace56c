"""The ``depthai`` sensor. Without an OAK device this exercises: the no-device error through
``navaid run`` (exit status, time, one line, no traceback), ``navaid plugins``, and — on host-only
depthai v3 pipelines — the Sync node with the plugin's non-blocking keep-last queue (fed by hand,
and fed by a ``ReplayVideo`` node replaying an mp4 plus a host node making depth), the conversion
of real ``dai.ImgFrame``/``dai.IMUData`` messages into a Frame, and the intrinsics/IMU extrinsics
read from a ``dai.CalibrationHandler``. The device graph itself (Camera, StereoDepth, ToF,
ImageAlign, IMU nodes) cannot be created without a device (depthai: "Pipeline is host only, cannot
create device node"); ``test_device_frames`` runs it when a device is attached."""

from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from navaid import RunContext, SensorError
from navaid_plugins.depthai_sensor import (
    DepthaiConfig,
    DepthaiSensor,
    _dai,
    add_sync,
    camera_from_imu_rotation,
    frame_from_group,
    imu_samples,
    intrinsics_from_calibration,
)

dai = _dai()
NAVAID = Path(sys.executable).with_name("navaid")
HAS_DEVICE = bool(dai.Device.getAllAvailableDevices())
no_device = pytest.mark.skipif(HAS_DEVICE, reason="an OAK device is attached")


def img(array: np.ndarray, kind, t: float, seq: int):
    frame = dai.ImgFrame()
    if kind == dai.ImgFrame.Type.RGB888i:
        frame.setCvFrame(array, kind)
    else:
        frame.setFrame(array)
        frame.setType(kind)
        frame.setWidth(array.shape[1])
        frame.setHeight(array.shape[0])
    stamp = datetime.timedelta(seconds=t)
    frame.setTimestamp(stamp)
    frame.setTimestampDevice(stamp)
    frame.setSequenceNum(seq)
    return frame


@no_device
def test_navaid_run_without_a_device_fails_fast_in_one_line(tmp_path):
    profile = tmp_path / "oak.yaml"
    profile.write_text("name: oak\nsensor: {plugin: depthai}\nrun: {mode: realtime}\n")
    env = {**os.environ, "NAVAID_PLUGINS": "depthai"}  # time the sensor, not other plugins' imports
    t0 = time.monotonic()
    proc = subprocess.run(
        [str(NAVAID), "run", str(profile), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True, text=True, timeout=60, env=env,
    )
    elapsed = time.monotonic() - t0
    assert proc.returncode == 1
    assert elapsed < 5.0
    assert "Traceback" not in proc.stderr and "[depthai]" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert errors == [
        "error: the sensor failed: no depthai device found (no OAK camera on USB or the network; "
        "in a container pass /dev/bus/usb)"
    ]
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["frames"] == 0 and report["sensor_error"].startswith("no depthai device found")


@no_device
def test_open_without_a_device_names_the_wanted_one():
    sensor = DepthaiSensor(DepthaiConfig(device="1844301011B546F500"), RunContext())
    t0 = time.monotonic()
    with pytest.raises(SensorError, match="no depthai device found matching '1844301011B546F500'"):
        sensor.open()
    assert time.monotonic() - t0 < 5.0
    sensor.close()


def test_navaid_plugins_lists_depthai():
    proc = subprocess.run([str(NAVAID), "plugins", "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    row = next(r for r in json.loads(proc.stdout) if r["name"] == "depthai")
    assert row["status"] == "ok" and row["kind"] == "sensor"
    assert "navaid_plugins.depthai_sensor" in row["source"]


def test_host_sync_keep_last_queue_and_frame_conversion():
    """A host-only pipeline: the plugin's Sync node (run on the host) pairs colour and depth; its
    keep-last queue holds only the newest group; the group converts into a Frame."""
    pipeline = dai.Pipeline(False)
    sync, queue = add_sync(pipeline, 1 / 30, run_on_host=True)
    color_in = sync.inputs["color"].createInputQueue()
    depth_in = sync.inputs["depth"].createInputQueue()
    pipeline.start()
    try:
        for k in range(5):
            t = 10.0 + k / 30
            color_in.send(img(np.full((40, 64, 3), k, np.uint8), dai.ImgFrame.Type.RGB888i, t, k))
            depth = np.full((40, 64), 1000 + k, np.uint16)
            depth[0, 0] = 0
            depth_in.send(img(depth, dai.ImgFrame.Type.RAW16, t + 0.004, k))  # within half a period
        time.sleep(1.0)  # let every pair through the Sync node
        group = queue.tryGet()
        assert group is not None and queue.tryGet() is None  # only the newest group was kept
    finally:
        pipeline.stop()
    assert sorted(group.getMessageNames()) == ["color", "depth"]
    assert group["color"].getSequenceNum() == 4
    intrinsics = _calibration_intrinsics(64, 40)
    frame = frame_from_group(group, 7, intrinsics, [])
    assert frame.index == 7 and frame.timestamp == pytest.approx(10.0 + 4 / 30)
    assert frame.color.shape == (40, 64, 3) and (frame.color == 4).all()
    assert frame.depth.dtype == np.float32 and frame.depth[5, 5] == np.float32(1.004)
    assert frame.depth[0, 0] == 0
    assert frame.intrinsics is intrinsics


class DepthFromColour(dai.node.ThreadedHostNode):
    """Host node: for each colour frame, a uint16 depth frame (1500 + sequence number, mm) with
    the same timestamps and sequence number."""

    def __init__(self):
        super().__init__()
        self.input = self.createInput()
        self.output = self.createOutput()

    def run(self):
        while self.isRunning():
            try:
                colour = self.input.get()
            except dai.MessageQueue.QueueException:  # the pipeline is stopping
                break
            depth = np.full((colour.getHeight(), colour.getWidth()), 1500 + colour.getSequenceNum(), np.uint16)
            message = img(depth, dai.ImgFrame.Type.RAW16, 0.0, colour.getSequenceNum())
            message.setTimestamp(colour.getTimestamp())
            message.setTimestampDevice(colour.getTimestampDevice())
            self.output.send(message)


@pytest.mark.xfail(
    strict=False,
    reason="depthai 3.12: this host-only pipeline (ReplayVideo + ThreadedHostNode + host Sync) "
    "hangs in some runs; it runs in a subprocess with a timeout so the suite never blocks",
)
def test_replay_node_through_the_host_sync_queue(tmp_path):
    """ReplayVideo (depthai's replay node, on the host) → Sync with a host depth node → the
    plugin's keep-last queue → Frames (see ``replay_through_host_sync``)."""
    code = f"from tests.sensors.test_depthai import replay_through_host_sync as r; r({str(tmp_path)!r})"
    root = Path(__file__).resolve().parents[2]
    try:
        proc = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        pytest.fail("the depthai host pipeline hung for 20 s")
    assert proc.returncode == 0, proc.stderr


def replay_through_host_sync(folder: str) -> None:
    import imageio.v2 as imageio

    video = Path(folder) / "colour.mp4"
    with imageio.get_writer(video, fps=30, codec="libx264", quality=8, macro_block_size=16) as writer:
        for k in range(30):
            writer.append_data(np.full((400, 640, 3), 4 * k, np.uint8))
    pipeline = dai.Pipeline(False)
    replay = pipeline.create(dai.node.ReplayVideo)
    replay.setReplayVideoFile(video)
    replay.setOutFrameType(dai.ImgFrame.Type.RGB888i)
    replay.setLoop(True)
    replay.setFps(30)
    depth = pipeline.create(DepthFromColour)
    sync, queue = add_sync(pipeline, 1 / 30, run_on_host=True)
    replay.out.link(depth.input)
    replay.out.link(sync.inputs["color"])
    depth.output.link(sync.inputs["depth"])
    intrinsics = _calibration_intrinsics(640, 400)
    frames = []
    pipeline.start()
    try:
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            group = queue.tryGet()
            if group is not None:
                seq = group["color"].getSequenceNum()
                assert group["depth"].getSequenceNum() == seq  # paired by timestamp
                frame = frame_from_group(group, len(frames), intrinsics, [])
                assert frame.depth[0, 0] == np.float32((1500 + seq) / 1000)
                frames.append(frame)
            time.sleep(0.01)
    finally:
        pipeline.stop()
    assert len(frames) >= 15
    assert all(f.color.shape == (400, 640, 3) and f.depth.shape == (400, 640) for f in frames)
    stamps = [f.timestamp for f in frames]
    assert stamps == sorted(stamps)


def _calibration_intrinsics(width: int, height: int):
    calibration = dai.CalibrationHandler()
    socket = dai.CameraBoardSocket.CAM_A
    calibration.setCameraIntrinsics(socket, [[1500.0, 0, 960], [0, 1500, 540], [0, 0, 1]], 1920, 1080)
    calibration.setDistortionCoefficients(socket, [0.1, -0.2, 0.001, 0.002, 0.05] + [0.0] * 9)
    return intrinsics_from_calibration(calibration, socket, width, height)


def test_intrinsics_from_the_calibration():
    k = _calibration_intrinsics(640, 360)  # 1920×1080 scaled by 1/3
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (640, 360, 500.0, 500.0, 320.0, 180.0)
    assert k.distortion == pytest.approx((0.1, -0.2, 0.001, 0.002, 0.05))
    k = _calibration_intrinsics(640, 400)  # aspect kept: scaled by 400/1080, centre-cropped
    assert k.fx == pytest.approx(1500 * 400 / 1080, rel=1e-6) and (k.cx, k.cy) == (320.0, 200.0)


def test_imu_samples_are_rotated_into_the_camera_frame():
    calibration = dai.CalibrationHandler()
    socket = dai.CameraBoardSocket.CAM_A
    assert camera_from_imu_rotation(calibration, socket) is None  # no calibration yet
    calibration.setCameraIntrinsics(socket, [[1500.0, 0, 960], [0, 1500, 540], [0, 0, 1]], 1920, 1080)
    r = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # IMU x → camera y, IMU y → camera −x
    calibration.setImuExtrinsics(socket, r, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    rotation = camera_from_imu_rotation(calibration, socket)
    np.testing.assert_allclose(rotation, r)

    def packet(t: float, accel, gyro):
        p = dai.IMUPacket()
        a, g = dai.IMUReportAccelerometer(), dai.IMUReportGyroscope()
        a.x, a.y, a.z = accel
        g.x, g.y, g.z = gyro
        for report in (a, g):
            stamp = report.tsDevice
            stamp.sec, stamp.nsec = int(t), int(round((t - int(t)) * 1e9))
            report.tsDevice = stamp
        p.acceleroMeter, p.gyroscope = a, g
        return p

    batch_late, batch_early = dai.IMUData(), dai.IMUData()
    batch_late.packets = [packet(2.5, (9.8, 0.0, 0.0), (0.0, 0.1, 0.0))]
    batch_early.packets = [packet(2.0, (0.0, 9.8, 0.0), (0.2, 0.0, 0.0))]
    samples = imu_samples([batch_late, batch_early], rotation)
    assert [s.timestamp for s in samples] == [2.0, 2.5]
    assert samples[0].accel == pytest.approx((-9.8, 0.0, 0.0), abs=1e-5)
    assert samples[0].gyro == pytest.approx((0.0, 0.2, 0.0), abs=1e-6)
    assert samples[1].accel == pytest.approx((0.0, 9.8, 0.0), abs=1e-5)
    assert samples[1].gyro == pytest.approx((-0.1, 0.0, 0.0), abs=1e-6)


@pytest.mark.skipif(not HAS_DEVICE, reason="no OAK device attached (the device graph needs one)")
def test_device_frames():
    sensor = DepthaiSensor(DepthaiConfig(), RunContext())
    sensor.open()
    try:
        frames = [sensor.read() for _ in range(10)]
    finally:
        sensor.close()
    assert all(f.color.shape == (400, 640, 3) and f.depth.shape == (400, 640) for f in frames)
    stamps = [f.timestamp for f in frames]
    assert stamps == sorted(stamps) and len(set(stamps)) == 10
