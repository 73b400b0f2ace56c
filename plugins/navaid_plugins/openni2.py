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
RGB uint8; ``timestamp`` the depth frame's device timestamp (µs → s); colour is paired with the
depth frame whose device timestamp is nearest (within half a frame period). Intrinsics from the
stream's field of view (OpenNI's own model, ``fx = W / (2·tan(hfov/2))``, ``cx = W/2``) or, when
the device does not report it, the Xtion Pro Live's (58.6° × 45.6°, PS1080's reported FOV).

No device, or no frame for ``timeout_s`` (unplugged mid-run) → :class:`~navaid.SensorError`
naming the URI; the core then ends the run cleanly with a non-zero exit.

The runtime folder: ``openni.openni2.initialize(dir)`` loads ``dir/libOpenNI2.so`` and OpenNI2
then loads its drivers from ``dir/OpenNI2/Drivers``. Debian installs only ``libOpenNI2.so.0``, so
the plugin makes a folder under ``~/.cache/navaid/openni2`` (or the temp folder) with those two
names linked to the system files. OpenNI2 is initialised once per process and never shut down:
with Debian's 2.2.0.33 runtime ``oniShutdown`` segfaults once a Dummy stream has run (the
bindings register it with ``atexit``; the plugin unregisters it).
"""

from __future__ import annotations

import atexit
import glob
import math
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from openni import openni2
from pydantic import Field

from navaid import Frame, Intrinsics, PluginConfig, Sensor, SensorError, hookimpl

__all__ = ["OpenNI2Sensor", "OpenNI2Config", "runtime_dir", "choose_mode", "XTION_FOV_RAD"]

#: Field of view (horizontal, vertical) in radians that PS1080 (Xtion Pro Live, Carmine 1.08)
#: reports for its depth and colour streams at 640×480.
XTION_FOV_RAD = (1.0225, 0.7949)

#: depth pixel format → depth units per metre
_DEPTH_FORMATS = {
    openni2.PIXEL_FORMAT_DEPTH_1_MM: 1000.0,
    openni2.PIXEL_FORMAT_DEPTH_100_UM: 10000.0,
}
_COLOR_FORMATS = (openni2.PIXEL_FORMAT_RGB888,)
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
        self._last_color: tuple[int, np.ndarray] | None = None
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
            if self.is_file and not Path(self.uri).is_file():
                raise SensorError(f"OpenNI2 recording {self.uri} does not exist")
            return openni2.Device(self.uri.encode())
        except SensorError:
            raise
        except Exception as exc:  # noqa: BLE001 - OpenNIError carries the runtime's reason
            raise SensorError(f"cannot open OpenNI2 device {self.uri!r}: {exc}") from None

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
    def _wait(self, stream, label: str) -> None:
        ready = openni2.wait_for_any_stream([stream], timeout=self.config.timeout_s)
        if ready is None:
            raise SensorError(
                f"OpenNI2 device {self.uri!r}: no {label} frame for {self.config.timeout_s:g} s "
                "(unplugged, or a recording that delivers no frames)"
            )

    def _read_depth(self) -> tuple[int, np.ndarray]:
        self._wait(self._depth, "depth")
        frame = self._depth.read_frame()
        try:
            raw = np.frombuffer(frame.get_buffer_as_uint8(), dtype=np.uint8)
            rows = raw.reshape(frame.height, frame.stride)[:, : frame.width * 2]
            depth = rows.copy().view(np.uint16).astype(np.float32) / np.float32(self._units_per_m)
            return int(frame.timestamp), depth
        finally:
            frame.close()

    def _read_color(self) -> tuple[int, np.ndarray]:
        self._wait(self._color, "color")
        frame = self._color.read_frame()
        try:
            raw = np.frombuffer(frame.get_buffer_as_uint8(), dtype=np.uint8)
            rows = raw.reshape(frame.height, frame.stride)[:, : frame.width * 3]
            return int(frame.timestamp), rows.reshape(frame.height, frame.width, 3).copy()
        finally:
            frame.close()

    def _paired_color(self, t_depth: int) -> np.ndarray:
        """The colour frame nearest ``t_depth`` (µs): read until one is within half a period or
        newer than the depth frame."""
        half = self._period_us / 2.0
        color = self._last_color
        for _ in range(4):
            if color is not None and color[0] >= t_depth - half:
                break
            color = self._read_color()
        self._last_color = color
        return color[1]

    def read(self) -> Frame | None:
        if self._file_frames is not None and self._frames >= self._file_frames:
            return None
        try:
            t_depth, depth = self._read_depth()
            color = self._paired_color(t_depth) if self._color is not None else None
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
            "intrinsics": self.intrinsics.to_json() if self.intrinsics else None,
        }

    def _close(self) -> None:
        streams = [s for s in (self._depth, self._color) if s is not None]
        # The Dummy device's stream threads (Debian 2.2.0.33) miss a stop that comes before their
        # first frame, and only notice one at their next frame tick; a stream destroyed while its
        # thread runs is written to after it was freed (a segfault, often at exit). So: let each
        # stream deliver a frame, stop them, wait two frame periods, then destroy them.
        for stream in streams if self._started else ():
            try:
                openni2.wait_for_any_stream([stream], timeout=min(1.0, self.config.timeout_s))
            except Exception:  # noqa: BLE001 - a lost device delivers nothing
                pass
        for stream in streams:
            try:
                stream.stop()
            except Exception:  # noqa: BLE001 - a lost device cannot be stopped
                pass
        if streams:
            time.sleep(max(0.1, 2e-6 * self._period_us))
        for stream in streams:
            try:
                stream.close()
            except Exception:  # noqa: BLE001
                pass
        if self._device is not None:
            try:
                self._device.close()
            except Exception:  # noqa: BLE001
                pass


@hookimpl
def navaid_register_plugins(register):
    register(OpenNI2Sensor)
