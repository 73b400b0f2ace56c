"""Sensor plugin ``openni2``: an OpenNI2 RGB-D camera (Asus Xtion Pro Live, PrimeSense Carmine),
OpenNI2's Dummy device, or an ``.oni`` recording, through the OpenNI2 runtime (Debian's
``libopenni2-0``) and PyPI's ``openni`` bindings.

What it sets on the device: depth registered to colour (``IMAGE_REGISTRATION_DEPTH_TO_COLOR``),
depth/colour frame sync, mirroring off — each only where the device supports it (the Dummy device
supports none of them; a warning says so once). Video modes: the requested ``width``×``height``
@ ``fps``, else the nearest supported mode with a warning (``strict: true`` makes it an error).
Nearness is ``|ln(w·h / W·H)| + |ln(fps / FPS)|`` (pixel count and rate ratios), ties broken
towards the larger mode.

Frames: ``depth`` float32 metres (0 = invalid) from ``DEPTH_1_MM`` or ``DEPTH_100_UM``; ``color``
RGB uint8; ``timestamp`` the depth frame's device timestamp (µs → s); colour is the frame nearest
in device time among those that came before the next depth frame (both streams are read as their
frames come), or, in a recording (whose streams are each timed from their own first frame), the
colour frame of the same index.
Intrinsics from the stream's field of view (OpenNI's own model, ``fx = W / (2·tan(hfov/2))``,
``cx = W/2``) or, when the device does not report it, the Xtion Pro Live's (58.6° × 45.6°,
PS1080's reported FOV).
OpenNI2 keeps only the newest frame of a stream, so a frame not read before the next one arrives
is lost: ``stats()["missed_frames"]`` counts them (gaps in the device's depth frame index).

No device, or no frame for ``timeout_s`` (unplugged mid-run) → :class:`~navaid.SensorError`
naming the URI; the core then ends the run cleanly with a non-zero exit.

``.oni`` recordings: :func:`record_oni` (``navaid openni2 record``) records with OpenNI2's own
Recorder; playback uses OpenNI2's own file device. OniFile 2.2.0.33 drops every frame of a stream
recorded without a cropping property (the Dummy device has none), so :func:`record_oni` adds the
missing ``xnCropping`` records (:func:`add_cropping_records`, ``navaid openni2 fix-oni``) and the
sensor refuses, naming the fix, a file that lacks them (:func:`oni_streams_without_cropping`).

The runtime folder: ``openni.openni2.initialize(dir)`` loads ``dir/libOpenNI2.so`` and OpenNI2
then loads its drivers from ``dir/OpenNI2/Drivers``. Debian installs only ``libOpenNI2.so.0``, so
the plugin makes a folder under ``~/.cache/navaid/openni2`` (or the temp folder) with those two
names linked to the system files. OpenNI2 is initialised once per process and never shut down:
with Debian's 2.2.0.33 runtime ``oniShutdown`` segfaults once a Dummy stream has run (the
bindings register it with ``atexit``; the plugin unregisters it).
"""

from __future__ import annotations

import atexit
import bisect
import glob
import math
import os
import shutil
import struct
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Callable, Iterator

import click
import numpy as np
from openni import openni2
from pydantic import Field

from navaid import Frame, Intrinsics, PluginConfig, Sensor, SensorError, hookimpl

__all__ = [
    "OpenNI2Sensor", "OpenNI2Config", "runtime_dir", "choose_mode", "XTION_FOV_RAD",
    "oni_streams_without_cropping", "add_cropping_records", "record_oni",
]

#: Field of view (horizontal, vertical) in radians that PS1080 (Xtion Pro Live, Carmine 1.08)
#: reports for its depth and colour streams at 640×480.
XTION_FOV_RAD = (1.0225, 0.7949)

#: depth pixel format → depth units per metre
_DEPTH_FORMATS = {
    openni2.PIXEL_FORMAT_DEPTH_1_MM: 1000.0,
    openni2.PIXEL_FORMAT_DEPTH_100_UM: 10000.0,
}
_COLOR_FORMATS = (openni2.PIXEL_FORMAT_RGB888,)
#: the newest OpenNI2 runtime known to drop the frames of .oni streams without a cropping record
#: (Debian's libopenni2-0 2.2.0.33; see :func:`oni_streams_without_cropping`)
_PLAYER_NEEDS_CROPPING_UP_TO = (2, 2, 0, 33)
_init_lock = threading.Lock()


class OpenNI2Config(PluginConfig):
    uri: str = Field(
        "any",
        description="device to open: `any` (the first camera found, never the Dummy), `Dummy` (OpenNI2's synthetic "
        "device), a device URI (e.g. `1d27/0601@1/5`), or the path of an .oni recording",
    )
    width: int = Field(640, gt=0, le=4096, description="requested image width (px)")
    height: int = Field(480, gt=0, le=4096, description="requested image height (px)")
    fps: int = Field(30, gt=0, le=240, description="requested frame rate (Hz)")
    strict: bool = Field(
        False,
        description="true: a video mode the device lacks is an error; false: use the nearest "
        "supported mode and warn",
    )
    color: bool = Field(True, description="stream colour too (false: depth only)")
    timeout_s: float = Field(
        2.0, gt=0, le=60, description="seconds without a frame before the device counts as lost (s, 0–60)"
    )
    runtime: str | None = Field(
        None,
        description="folder holding libOpenNI2.so and OpenNI2/Drivers; default: a cache folder "
        "linking the system's libOpenNI2.so.0 and its drivers",
    )


def _system_library() -> tuple[Path, Path]:
    """(libOpenNI2.so.0, OpenNI2/Drivers) of the system's OpenNI2 runtime (Debian libopenni2-0)."""
    for lib in sorted(glob.glob("/usr/lib/*/libOpenNI2.so.0")) + ["/usr/lib/libOpenNI2.so.0"]:
        drivers = Path(lib).parent / "OpenNI2" / "Drivers"
        if Path(lib).is_file() and drivers.is_dir():
            return Path(lib), drivers
    raise SensorError(
        "the OpenNI2 runtime libOpenNI2.so.0 is not installed (Debian/Ubuntu: apt install "
        "libopenni2-0), or give `runtime:` a folder holding libOpenNI2.so and OpenNI2/Drivers"
    )


def runtime_dir() -> Path:
    """A folder with ``libOpenNI2.so`` and ``OpenNI2/Drivers`` linked to the system runtime
    (created on first use under ``$XDG_CACHE_HOME``/``~/.cache``, else the temp folder)."""
    lib, drivers = _system_library()
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    for root in (cache / "navaid" / "openni2", Path(tempfile.gettempdir()) / f"navaid-openni2-{os.getuid()}"):
        try:
            (root / "OpenNI2").mkdir(parents=True, exist_ok=True)
            _link(root / "libOpenNI2.so", lib)
            _link(root / "OpenNI2" / "Drivers", drivers)
            return root
        except OSError:
            continue
    raise SensorError(f"cannot create an OpenNI2 runtime folder under {cache} or the temp folder")


def _link(link: Path, target: Path) -> None:
    if link.is_symlink() and Path(os.readlink(link)) == target:
        return
    tmp = link.with_name(link.name + f".{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(target)
    os.replace(tmp, link)  # atomic: concurrent processes never see a missing link


def _initialize(runtime: str | None) -> None:
    with _init_lock:
        if openni2.is_initialized():
            return
        folder = Path(runtime).expanduser() if runtime else runtime_dir()
        try:
            openni2.initialize(str(folder))
        except Exception as exc:  # noqa: BLE001 - the bindings raise a bare InitializationError
            raise SensorError(f"cannot initialise OpenNI2 from {folder}: {exc}") from None
        atexit.unregister(openni2.unload)  # oniShutdown segfaults after Dummy streams ran


def choose_mode(modes: list[Any], formats, width: int, height: int, fps: int):
    """The mode among ``modes`` (OniVideoMode) with a pixel format in ``formats`` nearest to
    ``width``×``height`` @ ``fps`` (see the module docstring), or None when none has such a format."""
    candidates = [m for m in modes if m.pixelFormat in formats]
    if not candidates:
        return None

    def cost(m) -> tuple[float, int]:
        area = math.log((m.resolutionX * m.resolutionY) / (width * height))
        rate = math.log(m.fps / fps)
        return abs(area) + abs(rate), -(m.resolutionX * m.resolutionY)

    return min(candidates, key=cost)


def _mode_text(m) -> str:
    return f"{m.resolutionX}×{m.resolutionY} @ {m.fps} Hz"


class OpenNI2Sensor(Sensor):
    """OpenNI2 RGB-D camera (Xtion Pro Live, Carmine), the Dummy device or an .oni recording."""

    name = "openni2"
    Config = OpenNI2Config
    provides = ("color", "depth")
    live = True

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.provides = ("color", "depth") if self.config.color else ("depth",)
        self.uri = self.config.uri
        self.is_file = self.uri.lower().endswith(".oni")
        self._device = None
        self._depth = None
        self._color = None
        self._units_per_m = 1000.0
        self._period_us = 1e6 / self.config.fps
        self._frames = 0
        self._started = False
        self._file_frames: int | None = None
        self._last_index: int | None = None  # the device's index of the last depth frame read
        self._missed = 0  # depth frames the device delivered that were not read (index gaps)
        self._last_color: tuple[int, int, np.ndarray] | None = None
        self._color_frames: int | None = None  # a recording's colour frames
        self._pending: deque[tuple[int, int, np.ndarray]] = deque()  # a recording's depth frames read ahead
        self._colors: dict[int, np.ndarray] = {}  # a recording's colour frames read, by index
        self._recent_colors: deque[tuple[int, int, np.ndarray]] = deque(maxlen=3)  # live: the last colour frames
        self._depths_read = 0
        self._colors_read = 0
        self.intrinsics: Intrinsics | None = None
        self.device_name = ""
        self.modes: dict[str, str] = {}
        self.unsupported: list[str] = []

    # -- opening -----------------------------------------------------------------------------
    def open(self) -> None:
        _initialize(self.config.runtime)
        self._device = self._open_device()
        info = self._device.get_device_info()
        self.device_name = f"{info.vendor.decode(errors='replace')} {info.name.decode(errors='replace')}".strip()
        self._depth = self._create_stream(openni2.SENSOR_DEPTH, _DEPTH_FORMATS, "depth")
        self._units_per_m = _DEPTH_FORMATS[self._depth.get_video_mode().pixelFormat]
        if self.config.color:
            self._color = self._create_stream(openni2.SENSOR_COLOR, _COLOR_FORMATS, "color")
        self._configure_device()
        mode = self._depth.get_video_mode()
        self._period_us = 1e6 / mode.fps
        self.intrinsics = self._intrinsics(mode.resolutionX, mode.resolutionY)
        if self.is_file:
            playback = self._device.playback
            playback.set_repeat_enabled(False)
            # manual stepping (every frame, in order) offline; the recorded pace in realtime
            playback.set_speed(-1.0 if self.context.mode == "offline" else 1.0)
            self._file_frames = playback.get_number_of_frames(self._depth)
            if self._color is not None:
                self._color_frames = playback.get_number_of_frames(self._color)
        for stream in (self._depth, self._color):
            if stream is not None:
                stream.start()
                self._started = True
        if self.unsupported:
            self.log.warning("%s (%s) does not support: %s", self.uri, self.device_name, "; ".join(self.unsupported))

    def _open_device(self):
        try:
            if self.uri == "any":
                # OpenNI2 lists the Dummy device once it has been opened in the process: not a camera
                uris = [u for u in openni2.Device.enumerate_uris() if u != b"Dummy"]
                if not uris:
                    raise SensorError("no OpenNI2 device found (uri: any); is the camera plugged in?")
                self.uri = uris[0].decode(errors="replace")
                return openni2.Device(uris[0])
            if self.is_file:
                self._check_recording()
            return openni2.Device(self.uri.encode())
        except SensorError:
            raise
        except Exception as exc:  # noqa: BLE001 - OpenNIError carries the runtime's reason
            raise SensorError(f"cannot open OpenNI2 device {self.uri!r}: {exc}") from None

    def _check_recording(self) -> None:
        """A missing file, a file that is not a complete ONI recording, or one whose streams
        OpenNI2 2.2.0.33's player would drop (no ``xnCropping`` record) → SensorError."""
        if not Path(self.uri).is_file():
            raise SensorError(f"OpenNI2 recording {self.uri} does not exist")
        try:
            missing = oni_streams_without_cropping(self.uri)
        except ValueError as exc:
            raise SensorError(f"OpenNI2 recording {self.uri} is not a playable .oni file: {exc}") from None
        v = openni2.get_version()
        if missing and (v.major, v.minor, v.maintenance, v.build) <= _PLAYER_NEEDS_CROPPING_UP_TO:
            raise SensorError(
                f"OpenNI2 recording {self.uri}: its {' and '.join(missing[n] for n in sorted(missing))} stream(s) have no xnCropping "
                f"record, and OpenNI2 {v.major}.{v.minor}.{v.maintenance}.{v.build}'s player drops every frame of such "
                f"a stream; `navaid openni2 fix-oni {self.uri}` adds the record"
            )

    def _create_stream(self, sensor_type, formats, label: str):
        if not self._device.has_sensor(sensor_type):
            raise SensorError(f"OpenNI2 device {self.uri!r} has no {label} sensor")
        stream = self._device.create_stream(sensor_type)
        modes = list(self._device.get_sensor_info(sensor_type).videoModes)
        c = self.config
        if self.is_file:  # a recording plays in the mode it was recorded in
            chosen = stream.get_video_mode()
        else:
            chosen = choose_mode(modes, formats, c.width, c.height, c.fps)
            if chosen is None:
                raise SensorError(f"OpenNI2 device {self.uri!r}: no {label} mode in a supported pixel format")
            exact = (chosen.resolutionX, chosen.resolutionY, chosen.fps) == (c.width, c.height, c.fps)
            if not exact:
                text = (
                    f"OpenNI2 device {self.uri!r} has no {label} mode {c.width}×{c.height} @ {c.fps} Hz; "
                    f"supported: {', '.join(sorted({_mode_text(m) for m in modes}))}"
                )
                if c.strict:
                    raise SensorError(text)
                self.log.warning("%s; using %s", text, _mode_text(chosen))
            current = stream.get_video_mode()
            same = (current.resolutionX, current.resolutionY, current.fps, current.pixelFormat) == (
                chosen.resolutionX, chosen.resolutionY, chosen.fps, chosen.pixelFormat)
            if not same:  # the Dummy device cannot set its (only) mode at all
                try:
                    stream.set_video_mode(chosen)
                except Exception as exc:  # noqa: BLE001
                    raise SensorError(
                        f"OpenNI2 device {self.uri!r}: cannot set {label} mode {_mode_text(chosen)}: {exc}"
                    ) from None
        self.modes[label] = _mode_text(chosen)
        return stream

    def _configure_device(self) -> None:
        """Registration, sync and mirroring; what the device lacks is listed in ``unsupported``."""
        if self.is_file:
            return
        if self._color is not None:
            if self._device.is_image_registration_mode_supported(openni2.IMAGE_REGISTRATION_DEPTH_TO_COLOR):
                self._device.set_image_registration_mode(openni2.IMAGE_REGISTRATION_DEPTH_TO_COLOR)
            else:
                self.unsupported.append("depth-to-colour registration (depth stays in the depth camera's frame)")
            try:
                self._device.set_depth_color_sync_enabled(True)
            except Exception:  # noqa: BLE001
                self.unsupported.append("depth/colour frame sync (frames paired by timestamp)")
        for label, stream in (("depth", self._depth), ("color", self._color)):
            if stream is None:
                continue
            try:
                stream.set_mirroring_enabled(False)
            except Exception:  # noqa: BLE001
                self.unsupported.append(f"{label} mirroring control")

    def _intrinsics(self, width: int, height: int) -> Intrinsics:
        """From the (registered-to) colour stream's field of view, else the Xtion's."""
        stream = self._color if self._color is not None else self._depth
        try:
            hfov, vfov = stream.get_horizontal_fov(), stream.get_vertical_fov()
        except Exception:  # noqa: BLE001 - the Dummy device and some recordings lack it
            hfov, vfov = XTION_FOV_RAD
            self.unsupported.append("field of view (Xtion Pro Live intrinsics assumed)")
        fx = width / (2.0 * math.tan(hfov / 2.0))
        fy = height / (2.0 * math.tan(vfov / 2.0))
        return Intrinsics(width, height, fx, fy, width / 2.0, height / 2.0)

    # -- reading -----------------------------------------------------------------------------
    def _wait(self, streams: list, label: str):
        """The first of ``streams`` with a frame; SensorError after ``timeout_s`` without one."""
        ready = openni2.wait_for_any_stream(streams, timeout=self.config.timeout_s)
        if ready is None:
            raise SensorError(
                f"OpenNI2 device {self.uri!r}: no {label} frame for {self.config.timeout_s:g} s "
                "(unplugged, or a recording that delivers no frames)"
            )
        return ready

    def _take_depth(self) -> tuple[int, int, np.ndarray]:
        """(device µs, the stream's frame index, depth in metres) of the depth frame waiting."""
        frame = self._depth.read_frame()
        try:
            index = frame.frameIndex
            if self._last_index is not None and index > self._last_index + 1:
                self._missed += index - self._last_index - 1
            self._last_index = index
            raw = np.frombuffer(frame.get_buffer_as_uint8(), dtype=np.uint8)
            units = raw.reshape(frame.height, frame.stride)[:, : frame.width * 2].view(np.uint16)
            # one allocation: the uint16 depth units → float32 metres, straight from OpenNI's buffer
            return int(frame.timestamp), index, np.divide(units, self._units_per_m, dtype=np.float32)
        finally:
            frame.close()

    def _take_color(self) -> tuple[int, int, np.ndarray]:
        """(device µs, the stream's frame index, RGB image) of the colour frame waiting."""
        frame = self._color.read_frame()
        try:
            raw = np.frombuffer(frame.get_buffer_as_uint8(), dtype=np.uint8)
            rows = raw.reshape(frame.height, frame.stride)[:, : frame.width * 3]
            return int(frame.timestamp), frame.frameIndex, rows.reshape(frame.height, frame.width, 3).copy()
        finally:
            frame.close()

    def _read_live(self) -> tuple[int, np.ndarray, np.ndarray | None]:
        """The next depth frame and the colour frame nearest it in device time among those that
        came before the next depth frame.

        Both streams are read as their frames come (OpenNI2 keeps one frame per stream: a depth
        frame not read before the next one is lost). A depth frame waits for a colour frame at
        most half a period older than it, or until the next depth frame comes: without frame
        sync the Dummy's colour frames fall behind its depth frames in wall time, and waiting for
        the same-time colour frame alone lost every other depth frame (22 fps)."""
        half = self._period_us / 2.0
        while True:
            if self._pending:
                t_depth, _, depth = self._pending[0]
                if self._color is None:
                    self._pending.popleft()
                    return t_depth, depth, None
                newest = self._recent_colors[-1][0] if self._recent_colors else None
                if (newest is not None and newest >= t_depth - half) or len(self._pending) > 1:
                    self._pending.popleft()
                    if not self._recent_colors:  # no colour frame yet: wait for the first
                        self._wait([self._color], "color")
                        self._recent_colors.append(self._take_color())
                    nearest = min(self._recent_colors, key=lambda c: abs(c[0] - t_depth))
                    return t_depth, depth, nearest[2]
            streams = [self._depth] if self._color is None else [self._depth, self._color]
            if self._wait(streams, "depth") is self._depth:
                self._pending.append(self._take_depth())
            else:
                self._recent_colors.append(self._take_color())

    def _read_recording(self) -> tuple[int, np.ndarray, np.ndarray | None]:
        """A recording's next depth frame and the colour frame of the same index (the last one
        when the colour stream is shorter): OpenNI2's Recorder times each stream from its own
        first frame, so times do not pair a file's streams.

        The streams are read in the file's order, each frame as soon as the player delivers it
        (stepping, the player delivers one record per wait), so that none is overwritten in
        OpenNI2's one-frame holder; depth frames wait in ``_pending`` for their colour frame."""
        while True:
            if self._pending:
                t_depth, index, depth = self._pending[0]
                newest = self._last_color[1] if self._last_color is not None else 0
                if self._color is None or newest >= index or self._colors_read >= self._color_frames:
                    self._pending.popleft()
                    return t_depth, depth, self._recorded_color(index)
            streams = [self._depth] if self._depths_read < self._file_frames else []
            if self._color is not None and self._colors_read < self._color_frames:
                streams.append(self._color)
            if self._wait(streams, "depth" if self._depth in streams else "color") is self._depth:
                self._pending.append(self._take_depth())
                self._depths_read += 1
            else:
                self._last_color = self._take_color()
                self._colors[self._last_color[1]] = self._last_color[2]
                self._colors_read += 1

    def _recorded_color(self, index: int) -> np.ndarray | None:
        """The colour frame of ``index`` (else the newest before it, else the first), forgetting
        older ones."""
        if not self._colors:
            return None
        earlier = [i for i in self._colors if i <= index]
        chosen = index if index in self._colors else max(earlier) if earlier else min(self._colors)
        for i in [i for i in self._colors if i < chosen]:
            del self._colors[i]
        return self._colors[chosen]

    def read(self) -> Frame | None:
        if self._file_frames is not None and self._frames >= self._file_frames:
            return None
        try:
            t_depth, depth, color = self._read_recording() if self.is_file else self._read_live()
        except SensorError:
            raise
        except Exception as exc:  # noqa: BLE001 - OpenNIError: the device went away
            raise SensorError(f"OpenNI2 device {self.uri!r} failed: {exc}") from None
        frame = Frame(
            index=self._frames,
            timestamp=t_depth * 1e-6,
            receive_time=time.time(),
            intrinsics=self.intrinsics,
            color=color,
            depth=depth,
        )
        self._frames += 1
        return frame

    def expected_frames(self) -> int | None:
        return self._file_frames

    def stats(self) -> dict[str, Any]:
        return {
            "uri": self.uri,
            "device": self.device_name,
            "modes": self.modes,
            "unsupported": self.unsupported,
            "missed_frames": self._missed,
            "intrinsics": self.intrinsics.to_json() if self.intrinsics else None,
        }

    def _stop_streams(self) -> None:
        """Stop the streams so that no driver thread delivers frames any more (idempotent).

        The Dummy device's stream threads (Debian 2.2.0.33) miss a stop that comes before their
        first frame, and only notice one at their next frame tick; a stream destroyed while its
        thread runs is written to after it was freed (a segfault, often at exit). So: let each
        stream deliver a frame, stop them, wait two frame periods."""
        streams = [s for s in (self._depth, self._color) if s is not None]
        started, self._started = self._started, False
        for stream in streams if started else ():
            try:
                openni2.wait_for_any_stream([stream], timeout=min(1.0, self.config.timeout_s))
            except Exception:  # noqa: BLE001 - a lost device delivers nothing
                pass
        for stream in streams:
            try:
                stream.stop()
            except Exception:  # noqa: BLE001 - a lost device cannot be stopped
                pass
        if started:
            time.sleep(max(0.1, 2e-6 * self._period_us))

    def _close(self) -> None:
        self._stop_streams()
        for stream in (self._depth, self._color):
            if stream is None:
                continue
            try:
                stream.close()
            except Exception:  # noqa: BLE001
                pass
        if self._device is not None:
            try:
                self._device.close()
            except Exception:  # noqa: BLE001
                pass


# -- .oni recordings ---------------------------------------------------------------------------
# OpenNI's file format (facts from OpenNI2's Source/Core/OniDataRecords.{h,cpp} and
# OniFileRecorder.cpp, and Source/Drivers/OniFile/PlayerNode.cpp, PlayerDevice.cpp,
# PlayerStream.cpp). All integers little-endian, structures packed. The file header (24 bytes) is
# followed by records; every record starts with a 28-byte header; its fields (the header
# included) come next, then its payload.

_ONI_FILE_HEADER = struct.Struct("<4sBBHIQI")  # "NI10", version 1.0.1.0, max timestamp, max node id
#: magic "NIR\0", record type, node id, fields size (the header included), payload size, undo
#: position (file offset of the previous record of the same property or stream; 0: none)
_ONI_RECORD = struct.Struct("<IIIIIQ")
_ONI_MAGIC = 0x0052494E
_ONI_NODE_ADDED_TYPES = (0x02, 0x0C, 0x0D)  # v1.0.0.4, v1.0.0.5, current (ends with the seek-table offset)
_ONI_NODE_ADDED = 0x0D
_ONI_PROPERTY_TYPES = (0x03, 0x04, 0x05, 0x06)  # int, real, string, general
_ONI_GENERAL_PROPERTY = 0x06
_ONI_NEW_DATA = 0x0A
_ONI_END = 0x0B
_ONI_SEEK_TABLE = 0x0E
_ONI_SEEK_ENTRY = struct.Struct("<QIQ")  # timestamp, configuration id, file offset of the frame's record
_ONI_STREAM_NODE_TYPES = (2, 3, 5)  # depth, image, IR
_ONI_NAME_FIELD_MAX = 4 + 256  # u32 length + at most ONI_MAX_STR bytes (NUL included)
#: XnCropping {XnBool bEnabled; XnUInt16 nXOffset, nYOffset, nXSize, nYSize}, cropping off
#: (12 bytes: the size OniFile's PlayerDevice::OnNodeGeneralPropChanged accepts)
_XN_CROPPING_OFF = struct.pack("<i4H", 0, 0, 0, 0, 0)
_XN_PROP_CROPPING = "xnCropping"


@dataclass(frozen=True)
class _OniRecord:
    pos: int  # file offset of the record
    type: int
    node: int
    fields_size: int  # the 28-byte header included
    payload_size: int
    undo: int
    name: str = ""  # the node's name (NODE_ADDED) or the property's (property records)
    node_type: int = 0  # NODE_ADDED only: 1 device, 2 depth, 3 image, 5 IR

    @property
    def end(self) -> int:
        return self.pos + self.fields_size + self.payload_size


def _oni_records(f: BinaryIO) -> Iterator[_OniRecord]:
    """The records of an open .oni file, up to and including its END record (headers and names
    only; payloads are skipped). ValueError when the file is not a complete ONI file."""
    f.seek(0)
    head = f.read(_ONI_FILE_HEADER.size)
    if len(head) < _ONI_FILE_HEADER.size or not head.startswith(b"NI10"):
        raise ValueError("not an ONI file (no NI10 header)")
    pos = _ONI_FILE_HEADER.size
    while True:
        f.seek(pos)
        raw = f.read(_ONI_RECORD.size + _ONI_NAME_FIELD_MAX + 4)
        if len(raw) < _ONI_RECORD.size:
            raise ValueError(f"the file ends at byte {pos} without an END record (an interrupted recording)")
        magic, rtype, node, fields_size, payload_size, undo = _ONI_RECORD.unpack_from(raw)
        if magic != _ONI_MAGIC or fields_size < _ONI_RECORD.size:
            raise ValueError(f"corrupt record at byte {pos}")
        name, node_type = "", 0
        if rtype in _ONI_NODE_ADDED_TYPES or rtype in _ONI_PROPERTY_TYPES:
            (length,) = struct.unpack_from("<I", raw, _ONI_RECORD.size)
            start = _ONI_RECORD.size + 4
            name = raw[start : start + length].split(b"\0", 1)[0].decode(errors="replace")
            if rtype in _ONI_NODE_ADDED_TYPES and len(raw) >= start + length + 4:
                (node_type,) = struct.unpack_from("<I", raw, start + length)
        record = _OniRecord(pos, rtype, node, fields_size, payload_size, undo, name, node_type)
        yield record
        if rtype == _ONI_END:
            return
        pos = record.end


def _missing_cropping(records: list[_OniRecord]) -> dict[int, str]:
    """{node id: node name} of the stream nodes whose first frame comes before any xnCropping
    record of theirs."""
    waiting: dict[int, str] = {}
    missing: dict[int, str] = {}
    for r in records:
        if r.type in _ONI_NODE_ADDED_TYPES and r.node_type in _ONI_STREAM_NODE_TYPES:
            waiting[r.node] = r.name
        elif r.type == _ONI_GENERAL_PROPERTY and r.name == _XN_PROP_CROPPING:
            waiting.pop(r.node, None)
        elif r.type == _ONI_NEW_DATA and r.node in waiting:
            missing[r.node] = waiting.pop(r.node)
    return missing


def oni_streams_without_cropping(path: str | Path) -> dict[int, str]:
    """{node id: stream name} of the streams of the .oni file ``path`` that have no ``xnCropping``
    record before their first frame.

    OpenNI2's Recorder writes that record only for streams that report
    ``ONI_STREAM_PROPERTY_CROPPING`` when attached (``FileRecorder::onAttach``); the Dummy
    device's streams report no property but the video mode. And OniFile 2.2.0.33 (Debian's
    ``libopenni2-0``) drops every frame of such a stream: ``PlayerStream::OnNewDataCallback``
    returns before making a frame when ``PlayerSource::GetProperty(ONI_STREAM_PROPERTY_CROPPING)``
    fails, and a source gets that property only from an ``xnCropping`` record
    (``PlayerDevice::OnNodeGeneralPropChanged``). ValueError when the file is not a complete ONI file."""
    with open(path, "rb") as f:
        return _missing_cropping(list(_oni_records(f)))


def _cropping_record(node: int) -> bytes:
    """A general-property record ``xnCropping`` = cropping off for ``node`` (no undo record)."""
    name = _XN_PROP_CROPPING.encode() + b"\0"
    fields = struct.pack("<I", len(name)) + name + struct.pack("<I", len(_XN_CROPPING_OFF)) + _XN_CROPPING_OFF
    return _ONI_RECORD.pack(_ONI_MAGIC, _ONI_GENERAL_PROPERTY, node, _ONI_RECORD.size + len(fields), 0, 0) + fields


def add_cropping_records(path: str | Path, out: str | Path | None = None) -> int:
    """Make the .oni recording ``path`` playable by OniFile 2.2.0.33: give every stream without
    one (see :func:`oni_streams_without_cropping`) an ``xnCropping`` record, cropping off, right
    after its NODE_ADDED record — what OpenNI2's Recorder writes for a device whose cropping is
    off. Every file offset the recording holds (undo positions, the NODE_ADDED seek-table offset,
    the seek-table entries) is moved by the bytes inserted before it. The zero bytes that
    OpenNI2's Recorder leaves after the END record are not copied.

    Writes ``out`` (default: ``path``, replaced atomically); returns the number of records added
    (0: nothing was missing and nothing was written). ValueError when ``path`` is not a complete
    ONI file."""
    path = Path(path)
    target = Path(out) if out is not None else path
    with open(path, "rb") as src:
        records = list(_oni_records(src))
        missing = _missing_cropping(records)
        if not missing:
            if target != path:
                shutil.copyfile(path, target)
            return 0
        inserts = {r.end: _cropping_record(r.node) for r in records
                   if r.type in _ONI_NODE_ADDED_TYPES and r.node in missing}
        points = sorted(inserts)
        shifts = np.cumsum([0] + [len(inserts[p]) for p in points]).tolist()

        def moved(offset: int) -> int:
            return offset + shifts[bisect.bisect_right(points, offset)] if offset else 0

        tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as dst:
                src.seek(0)
                dst.write(src.read(_ONI_FILE_HEADER.size))
                for r in records:
                    assert dst.tell() == moved(r.pos)
                    src.seek(r.pos)
                    fields = bytearray(src.read(r.fields_size))
                    if r.undo:
                        struct.pack_into("<Q", fields, 20, moved(r.undo))
                    if r.type == _ONI_NODE_ADDED:  # its last field: the seek table's offset
                        (table,) = struct.unpack_from("<Q", fields, r.fields_size - 8)
                        struct.pack_into("<Q", fields, r.fields_size - 8, moved(table))
                    dst.write(fields)
                    if r.type == _ONI_SEEK_TABLE:
                        entries = bytearray(src.read(r.payload_size))
                        for at in range(0, len(entries) - _ONI_SEEK_ENTRY.size + 1, _ONI_SEEK_ENTRY.size):
                            stamp, config, offset = _ONI_SEEK_ENTRY.unpack_from(entries, at)
                            _ONI_SEEK_ENTRY.pack_into(entries, at, stamp, config, moved(offset))
                        dst.write(entries)
                    else:
                        _copy_bytes(src, dst, r.payload_size)
                    dst.write(inserts.get(r.end, b""))
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
    return len(inserts)


def _copy_bytes(src: BinaryIO, dst: BinaryIO, n: int, chunk: int = 1 << 20) -> None:
    while n > 0:
        data = src.read(min(n, chunk))
        if not data:
            raise ValueError("the file ends inside a record")
        dst.write(data)
        n -= len(data)


def record_oni(uri: str, path: str | Path, frames: int, width: int = 640, height: int = 480,
               fps: int = 30, color: bool = True, on_frame: Callable[[Frame], None] | None = None,
               add_cropping: bool = True) -> int:
    """Record ``frames`` frames of the OpenNI2 device ``uri`` into the .oni file ``path`` with
    OpenNI2's own Recorder (depth: its lossless 16zT codec; colour uncompressed), then add the
    ``xnCropping`` records the streams lack (:func:`add_cropping_records`; ``add_cropping=False``
    keeps the Recorder's file as it is) so that OpenNI2's own player plays the file back.
    ``on_frame`` gets each frame read while recording. Returns the number of records added.

    The Recorder records every frame the device delivers between its start and stop (the frames
    read are among them) and stores timestamps relative to the first frame it recorded (whose
    timestamp is 0), not the device's clock (``FileRecorder`` message pump, MESSAGE_RECORD)."""
    try:  # OpenNI2 2.2.0.33 aborts the process at exit after failing to create a recorder's file
        Path(path).open("wb").close()
    except OSError as exc:
        raise SensorError(f"cannot write the recording {path}: {exc.strerror}") from None
    sensor = OpenNI2Sensor(OpenNI2Config(uri=uri, width=width, height=height, fps=fps, color=color))
    recorder = None
    try:
        sensor.open()
        try:
            recorder = openni2.Recorder(str(path).encode())
            for stream in (sensor._depth, sensor._color):
                if stream is not None:
                    recorder.attach(stream)
            recorder.start()
        except Exception as exc:  # noqa: BLE001 - OpenNIError carries the runtime's reason
            raise SensorError(f"cannot record OpenNI2 device {uri!r} into {path}: {exc}") from None
        for _ in range(frames):
            frame = sensor.read()
            if on_frame is not None:
                on_frame(frame)
    finally:
        if recorder is not None:
            recorder.stop()
            # Destroying a recorder (it detaches its streams) while a stream delivers a frame
            # deadlocks OpenNI2 2.2.0.33: the destroyer holds the recorder's stream list and waits
            # for the stream's recorder list, which the driver thread holds while it waits for
            # the recorder's stream list (Recorder::detachStream vs VideoStream::stream_NewFrame →
            # Recorder::record). So the streams stop first.
            sensor._stop_streams()
            recorder.close()  # writes the seek tables and the END record
        sensor.close()
    return add_cropping_records(path) if add_cropping else 0


@click.group("openni2")
def openni2_group() -> None:
    """OpenNI2 .oni recordings."""


@openni2_group.command("record")
@click.option("--uri", default="any", show_default=True, help="Device: any, Dummy, or a device URI.")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="The .oni file to write.")
@click.option("--max-frames", "frames", required=True, type=click.IntRange(min=1), help="Depth frames to record.")
@click.option("--width", default=640, show_default=True, type=click.IntRange(min=1), help="Image width (px).")
@click.option("--height", default=480, show_default=True, type=click.IntRange(min=1), help="Image height (px).")
@click.option("--fps", default=30, show_default=True, type=click.IntRange(min=1), help="Frame rate (Hz).")
@click.option("--no-color", is_flag=True, help="Depth only.")
def record_command(uri: str, out: Path, frames: int, width: int, height: int, fps: int, no_color: bool) -> None:
    """Record an OpenNI2 device with OpenNI2's Recorder into a .oni file playable by the
    `openni2` sensor (`uri: FILE.oni`)."""
    try:
        added = record_oni(uri, out, frames, width, height, fps, color=not no_color)
    except (SensorError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    note = f" ({added} xnCropping record(s) added)" if added else ""
    click.echo(f"recorded {frames} frames of {uri} into {out}{note}")


@openni2_group.command("fix-oni")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), help="Write here instead of in place.")
def fix_oni_command(path: Path, out: Path | None) -> None:
    """Add the xnCropping records that OpenNI2 2.2.0.33's player needs to a .oni recording whose
    streams lack them (e.g. recorded from the Dummy device)."""
    try:
        added = add_cropping_records(path, out)
    except ValueError as exc:
        raise click.ClickException(f"{path}: {exc}") from None
    click.echo(f"{out or path}: {added} xnCropping record(s) added" if added else f"{path}: nothing to add")


@hookimpl
def navaid_register_plugins(register):
    register(OpenNI2Sensor)


@hookimpl
def navaid_register_commands(cli):
    cli.add_command(openni2_group)
