"""Sensor plugin ``depthai``: a Luxonis OAK camera through depthai v3.

Graph (built on the device): the colour camera (the socket whose sensor is ``COLOR``, CAM_A on an
OAK-D) requests ``width``×``height`` RGB at ``fps``; depth comes from

* ``StereoDepth`` fed by the two mono cameras (CAM_B, CAM_C), aligned to the colour camera
  (``setDepthAlign``) and output at the colour size, or
* on OAK ToF models (a socket whose sensor is ``TOF``), the ``ToF`` node's depth aligned to the
  colour camera by an ``ImageAlign`` node;

colour and depth are paired by a ``Sync`` node (threshold half a frame period) into one
``MessageGroup`` per frame, read on the host from a non-blocking keep-last queue (size 1: a group
not taken before the next arrives is dropped). The IMU, when the device has one
(``getConnectedIMU() != "NONE"``), reports raw accelerometer and gyroscope samples at
``imu_rate_hz`` into a non-blocking queue of batches that is drained every frame; the samples are
rotated into the colour camera's frame with the calibration's IMU→camera extrinsics (an IMU
without them is dropped with a warning, since :class:`~navaid.ImuSample` is in the camera frame).

Frames: ``color`` RGB uint8, ``depth`` float32 m (the device's uint16 mm / 1000, 0 = invalid),
``timestamp`` the colour frame's device timestamp (s), ``imu`` the samples up to it.
Intrinsics: the device calibration's colour-camera matrix scaled to the output size
(``getCameraIntrinsics(socket, width, height)``, aspect kept as the camera's centre crop does)
and its first five distortion coefficients.

No device: :class:`~navaid.SensorError` "no depthai device found ..." from
``Device.getAllAvailableDevices()`` (well under a second) before anything else is tried.
depthai's own log is set to ``error`` (``DEPTHAI_LEVEL``, unless the user set it) so that its
import-time USB warning does not drown the one-line message.
"""

from __future__ import annotations

import datetime
import importlib.util
import os
import time
from typing import Any, Literal

import numpy as np
from pydantic import Field

from navaid import Frame, ImuSample, Intrinsics, PluginConfig, Sensor, SensorError, hookimpl

if importlib.util.find_spec("depthai") is None:  # reported by `navaid plugins` as unavailable
    raise ImportError("the depthai package is not installed (pip install depthai>=3)")

__all__ = [
    "DepthaiSensor",
    "DepthaiConfig",
    "intrinsics_from_calibration",
    "camera_from_imu_rotation",
    "add_sync",
    "frame_from_group",
    "imu_samples",
]


def _dai():
    """depthai, imported on first use (its import takes ~1.5 s and logs a USB warning)."""
    os.environ.setdefault("DEPTHAI_LEVEL", "error")
    import depthai

    return depthai


class DepthaiConfig(PluginConfig):
    device: str | None = Field(
        None, description="device to open: its id (MxId), IP address or name; default: the first one found"
    )
    width: int = Field(640, gt=0, le=4056, description="colour (and aligned depth) width (px)")
    height: int = Field(400, gt=0, le=3040, description="colour (and aligned depth) height (px)")
    fps: float = Field(30.0, gt=0, le=120, description="frame rate (Hz)")
    depth: Literal["auto", "stereo", "tof"] = Field(
        "auto", description="depth source: auto (ToF on OAK ToF models, else stereo), stereo or tof"
    )
    imu: bool = Field(True, description="read the IMU when the device has one")
    imu_rate_hz: int = Field(200, ge=10, le=1000, description="IMU sample rate (Hz)")
    timeout_s: float = Field(
        3.0, gt=0, le=60, description="seconds without a frame before the device counts as lost (s)"
    )


def intrinsics_from_calibration(calibration, socket, width: int, height: int) -> Intrinsics:
    """Pinhole intrinsics of ``socket`` at ``width``×``height`` from a ``dai.CalibrationHandler``."""
    k = np.asarray(calibration.getCameraIntrinsics(socket, width, height), dtype=np.float64)
    distortion = tuple(float(d) for d in calibration.getDistortionCoefficients(socket)[:5])
    return Intrinsics(width, height, k[0, 0], k[1, 1], k[0, 2], k[1, 2], distortion)


def camera_from_imu_rotation(calibration, socket) -> np.ndarray | None:
    """R (3×3) mapping IMU-frame vectors into ``socket``'s camera frame, or None when the
    calibration has no IMU extrinsics."""
    try:
        t = np.asarray(calibration.getImuToCameraExtrinsics(socket, True), dtype=np.float64)
    except RuntimeError:
        return None
    return t[:3, :3]


def add_sync(pipeline, period_s: float, run_on_host: bool = False):
    """A ``Sync`` node pairing inputs ``color`` and ``depth`` within half a frame period, and its
    host queue (non-blocking, keep-last: size 1). Returns (sync node, output queue)."""
    dai = _dai()
    sync = pipeline.create(dai.node.Sync)
    sync.setSyncThreshold(datetime.timedelta(seconds=period_s / 2))
    if run_on_host:
        sync.setRunOnHost(True)
    queue = sync.out.createOutputQueue(maxSize=1, blocking=False)
    return sync, queue


def imu_samples(batches, rotation: np.ndarray) -> list[ImuSample]:
    """Camera-frame samples of ``dai.IMUData`` batches (raw accelerometer m/s², gyroscope rad/s),
    paired per report, in time order; ``timestamp`` the accelerometer's device time (s)."""
    samples = []
    for batch in batches:
        for packet in batch.packets:
            a, g = packet.acceleroMeter, packet.gyroscope
            accel = rotation @ np.array([a.x, a.y, a.z], dtype=np.float64)
            gyro = rotation @ np.array([g.x, g.y, g.z], dtype=np.float64)
            samples.append(
                ImuSample(
                    a.getTimestampDevice().total_seconds(),
                    gyro=tuple(float(v) for v in gyro),
                    accel=tuple(float(v) for v in accel),
                )
            )
    samples.sort(key=lambda s: s.timestamp)
    return samples


def frame_from_group(group, index: int, intrinsics: Intrinsics, imu: list[ImuSample]) -> Frame:
    """A Frame from a Sync ``MessageGroup`` holding ``color`` (RGB888 ImgFrame) and ``depth``
    (uint16 mm ImgFrame)."""
    color_msg, depth_msg = group["color"], group["depth"]
    color = np.ascontiguousarray(color_msg.getCvFrame())
    if color.ndim == 2 or color.shape[2] != 3:
        raise SensorError(f"depthai colour frame has shape {color.shape}, expected H×W×3 RGB")
    depth_mm = np.asarray(depth_msg.getFrame())
    if depth_mm.dtype != np.uint16:
        raise SensorError(f"depthai depth frame is {depth_mm.dtype}, expected uint16 millimetres")
    return Frame(
        index=index,
        timestamp=color_msg.getTimestampDevice().total_seconds(),
        receive_time=time.time(),
        intrinsics=intrinsics,
        color=color,
        depth=depth_mm.astype(np.float32) / np.float32(1000.0),
        imu=imu,
    )


class DepthaiSensor(Sensor):
    """Luxonis OAK camera (depthai v3): colour + aligned stereo or ToF depth, IMU."""

    name = "depthai"
    Config = DepthaiConfig
    provides = ("color", "depth", "imu")
    live = True

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self._pipeline = None
        self._device = None
        self._frames_q = None
        self._imu_q = None
        self._queue_closed: type[Exception] = RuntimeError
        self._imu_rotation: np.ndarray | None = None
        self._imu_pending: list[ImuSample] = []
        self.intrinsics: Intrinsics | None = None
        self.depth_source = ""
        self.device_name = ""
        self._frames = 0

    # -- opening -----------------------------------------------------------------------------
    def _find_device(self, dai):
        found = dai.Device.getAllAvailableDevices()
        wanted = self.config.device
        if wanted:
            found = [d for d in found if wanted in (d.getDeviceId(), d.name)]
        if not found:
            which = f" matching {wanted!r}" if wanted else ""
            raise SensorError(
                f"no depthai device found{which} (no OAK camera on USB or the network; in a "
                "container pass /dev/bus/usb)"
            )
        return found[0]

    def open(self) -> None:
        dai = _dai()
        self._queue_closed = dai.MessageQueue.QueueException
        info = self._find_device(dai)
        try:
            self._device = dai.Device(info)
        except RuntimeError as exc:
            raise SensorError(f"cannot open depthai device {info.getDeviceId()}: {exc}") from None
        self.device_name = f"{self._device.getDeviceName()} ({info.getDeviceId()})"
        self._pipeline = dai.Pipeline(self._device)
        self._build(dai)
        self._pipeline.start()

    def _sockets(self, dai) -> tuple[Any, Any | None]:
        """(colour socket, ToF socket or None) from the device's camera features."""
        color = tof = None
        for feature in self._device.getConnectedCameraFeatures():
            types = set(feature.supportedTypes)
            if dai.CameraSensorType.TOF in types and tof is None:
                tof = feature.socket
            elif dai.CameraSensorType.COLOR in types and color is None:
                color = feature.socket
        if color is None:
            raise SensorError(f"depthai device {self.device_name} has no colour camera")
        return color, tof

    def _build(self, dai) -> None:
        c = self.config
        color_socket, tof_socket = self._sockets(dai)
        use_tof = c.depth == "tof" or (c.depth == "auto" and tof_socket is not None)
        if use_tof and tof_socket is None:
            raise SensorError(f"depthai device {self.device_name} has no ToF sensor (depth: tof)")
        p = self._pipeline
        camera = p.create(dai.node.Camera).build(color_socket)
        color_out = camera.requestOutput((c.width, c.height), dai.ImgFrame.Type.RGB888i, fps=c.fps)
        sync, self._frames_q = add_sync(p, 1.0 / c.fps)
        color_out.link(sync.inputs["color"])
        if use_tof:
            tof = p.create(dai.node.ToF).build(tof_socket)
            align = p.create(dai.node.ImageAlign)
            tof.depth.link(align.input)
            color_out.link(align.inputAlignTo)
            align.outputAligned.link(sync.inputs["depth"])
            self.depth_source = f"tof ({tof_socket.name})"
        else:
            stereo = p.create(dai.node.StereoDepth).build(autoCreateCameras=True, fps=c.fps)
            stereo.setDepthAlign(color_socket)
            stereo.setOutputSize(c.width, c.height)
            stereo.depth.link(sync.inputs["depth"])
            self.depth_source = "stereo"
        calibration = self._device.readCalibration()
        self.intrinsics = intrinsics_from_calibration(calibration, color_socket, c.width, c.height)
        if c.imu and self._device.getConnectedIMU() not in ("", "NONE"):
            self._imu_rotation = camera_from_imu_rotation(calibration, color_socket)
            if self._imu_rotation is None:
                self.log.warning("%s: the calibration has no IMU extrinsics; IMU not used", self.device_name)
            else:
                imu = p.create(dai.node.IMU)
                imu.enableIMUSensor([dai.IMUSensor.ACCELEROMETER_RAW, dai.IMUSensor.GYROSCOPE_RAW], c.imu_rate_hz)
                imu.setBatchReportThreshold(1)
                imu.setMaxBatchReports(10)
                self._imu_q = imu.out.createOutputQueue(maxSize=50, blocking=False)

    # -- reading -----------------------------------------------------------------------------
    def _imu_until(self, t: float) -> list[ImuSample]:
        if self._imu_q is None:
            return []
        self._imu_pending += imu_samples(self._imu_q.tryGetAll(), self._imu_rotation)
        now = [s for s in self._imu_pending if s.timestamp <= t]
        self._imu_pending = [s for s in self._imu_pending if s.timestamp > t]
        return now

    def read(self) -> Frame | None:
        deadline = time.monotonic() + self.config.timeout_s
        group = None
        while group is None:
            if self.context.stop_event.is_set():
                return None
            if not self._pipeline.isRunning():
                raise SensorError(f"depthai device {self.device_name}: the pipeline stopped (unplugged?)")
            try:
                group = self._frames_q.tryGet()
            except (RuntimeError, self._queue_closed) as exc:  # the queue closes when the device goes away
                raise SensorError(f"depthai device {self.device_name} failed: {exc}") from None
            if group is None:
                if time.monotonic() > deadline:
                    raise SensorError(
                        f"depthai device {self.device_name}: no frame for {self.config.timeout_s:g} s (unplugged?)"
                    )
                time.sleep(0.002)
        t = group["color"].getTimestampDevice().total_seconds()
        frame = frame_from_group(group, self._frames, self.intrinsics, self._imu_until(t))
        self._frames += 1
        return frame

    def stats(self) -> dict[str, Any]:
        return {
            "device": self.device_name,
            "depth_source": self.depth_source,
            "imu": self._imu_q is not None,
            "intrinsics": self.intrinsics.to_json() if self.intrinsics else None,
        }

    def _close(self) -> None:
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
        if self._device is not None:
            try:
                self._device.close()
            except RuntimeError:
                pass


@hookimpl
def navaid_register_plugins(register):
    register(DepthaiSensor)
