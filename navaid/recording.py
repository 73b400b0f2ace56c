"""navaid's native recording format: MCAP files, one channel per stream.

This module writes recordings (:class:`RecordingWriter`, and :class:`RecordingOutput` for
``navaid record``), converts other recordings (:func:`convert_recording`, ``navaid convert``) and
reads them back (:class:`RecordingReader`, used by the ``recording`` sensor). A truncated or
damaged file replays up to its last whole frame and says how much was lost.

Format, version 1
=================

The container is MCAP (https://mcap.dev/spec), written with the ``mcap`` library. Times are
nanoseconds as unsigned 64-bit integers; every JSON text is UTF-8.

File layout, in order:

1. The MCAP header: ``profile`` = ``"navaid"``, ``library`` = ``"navaid <version>"``.
2. A metadata record named ``navaid`` with the string fields ``format`` = ``"navaid-recording"``,
   ``format_version`` = ``"1"``, ``navaid_version``, ``created`` (ISO 8601, UTC), ``streams`` (comma
   list of the frame fields recorded, e.g. ``color,depth,imu,ground_truth_pose``; streams that only
   appear later are still given their channel) and ``source`` (free text: what was recorded).
3. Attachments (outside chunks): ``profile.yaml`` (media type ``application/yaml``; the resolved
   profile that produced the recording, as ``navaid profile show`` prints it; absent when unknown)
   and ``intrinsics.json`` (``application/json``; the first frame's intrinsics, the object of the
   ``intrinsics`` key below).
4. One chunk per frame, zstd-compressed, with the CRC-32 of its uncompressed records. A chunk
   holds the channel records of streams first used in it, then the frame's stream messages, then
   its ``/frame`` message last.
5. The standard MCAP summary (channels repeated, statistics, chunk, attachment and metadata
   indexes) and footer.

Every message carries ``publish_time`` = the capture time (``Frame.timestamp``, sensor clock),
``log_time`` = the receive time (``Frame.receive_time``, host Unix clock; for a converted recording,
which has no receive times, the capture time), ``sequence`` = the frame's index (uint32). All
channels are schemaless (schema id 0); ``message_encoding`` and the channel metadata describe the
bytes:

======================== ================ ========================================================
topic                    message_encoding payload
======================== ================ ========================================================
``/frame``               ``json``         the frame record (below)
``/color``               ``navaid-image`` PNG (8-bit RGB, lossless) or JPEG (lossy, compact) bytes;
                                          channel metadata ``format`` = ``png`` or ``jpeg``
``/depth``               ``navaid-depth`` ``png16``: a 16-bit grayscale PNG of depth units, metres =
                                          float32(unit) × float32(``depth_scale``), 0 = invalid;
                                          ``f32le``: raw little-endian float32 metres, row-major.
                                          Channel metadata ``depth_scale`` (metres per unit, a
                                          decimal float; "" when the first depth frame fits no
                                          16-bit grid, and then every frame is f32le), ``unit`` = m
``/amplitude``           ``navaid-array`` raw little-endian float32 H×W (``f32le``)
``/confidence``          ``navaid-array`` raw little-endian float32 H×W in [0, 1] (``f32le``)
``/points``              ``navaid-array`` raw little-endian float32 H×W×3, camera-frame XYZ in metres
``/imu``                 ``json``         a list of ``{"t": s, "gyro": [x, y, z] | null,
                                          "accel": [x, y, z] | null}`` (rad/s, m/s², camera frame)
``/ground_truth_pose``   ``json``         T_world_camera as a 4×4 nested list (row-major)
``/truth``               ``navaid-json``  the simulator's truth dict as JSON, with numpy arrays as
                                          ``{"$ndarray": {"dtype": "<f8", "shape": [..],
                                          "data": base64 of the C-order bytes}}`` and mappings with
                                          non-string keys as ``{"$dict": [[key, value], ...]}``
                                          (tuples come back as lists)
======================== ================ ========================================================

The frame record (``/frame``) is a JSON object::

    {"index": 0, "timestamp": 1305031229.528748, "receive_time": 1305031229.528748,
     "intrinsics": {"width": 640, "height": 480, "fx": 517.3, "fy": 516.5, "cx": 318.6,
                    "cy": 255.3, "distortion": [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]},
     "streams": {"color": {"encoding": "jpeg", "shape": [480, 640, 3]},
                 "depth": {"encoding": "png16", "shape": [480, 640]},
                 "imu": {"encoding": "json"}, "ground_truth_pose": {"encoding": "json"}}}

``timestamp`` and ``receive_time`` are the exact float seconds (the message times are these
rounded to nanoseconds). ``streams`` lists every stream message of this frame (same
``sequence``) with its encoding (``png``/``jpeg`` for colour, ``png16``/``f32le`` for depth,
``f32le`` for the arrays, ``json``/``navaid-json`` otherwise) and, for images, the array shape.
A frame is *whole* when its ``/frame`` message and every stream it lists were read and decoded.

Depth is lossless: the writer chooses at the first depth frame the first scale among the sensor's
``depth_scale`` (from the profile), 1/5000 (TUM, Kinect), 1/1000 (millimetres), 1/10000, 1/2000 and
1/4000 m for which ``float32(round(depth / scale)) × float32(scale)`` reproduces every float32 bit
of the depth and fits in 16 bits; that frame and every later one it reproduces exactly are
``png16``, any other is ``f32le``.

Reading damaged files
=====================

:class:`RecordingReader` walks the top-level records itself. A chunk whose CRC, decompression or
records fail, and a frame whose streams fail to decode, are skipped and counted
(``corrupt_frames``). When the record framing breaks (truncation, a damaged length) the reader
continues from the summary's chunk index if the file's end is intact; otherwise the rest of the
file is lost and :attr:`RecordingReader.lost` says how many bytes and frames.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io
import json
import logging
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Iterator, Literal, Mapping

import numpy as np
from pydantic import Field

from .plugin import Output, PluginConfig, RunContext, SensorError
from .state import Frame, ImuSample, Intrinsics, State

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "STREAM_TOPICS",
    "RecordingError",
    "RecordingWriter",
    "RecordingOutput",
    "RecordingReader",
    "convert_recording",
    "is_mcap",
]

log = logging.getLogger("navaid.recording")

FORMAT = "navaid-recording"
FORMAT_VERSION = 1
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: frame field → channel topic, in the order messages are written within a frame.
STREAM_TOPICS: dict[str, str] = {
    "color": "/color",
    "depth": "/depth",
    "amplitude": "/amplitude",
    "confidence": "/confidence",
    "points": "/points",
    "imu": "/imu",
    "ground_truth_pose": "/ground_truth_pose",
    "truth": "/truth",
}
FRAME_TOPIC = "/frame"
_ENCODING = {
    "/frame": "json",
    "/color": "navaid-image",
    "/depth": "navaid-depth",
    "/amplitude": "navaid-array",
    "/confidence": "navaid-array",
    "/points": "navaid-array",
    "/imu": "json",
    "/ground_truth_pose": "json",
    "/truth": "navaid-json",
}
#: metres per 16-bit unit tried, in order, after the sensor's own ``depth_scale``.
DEPTH_SCALES = (1 / 5000, 1 / 1000, 1 / 10000, 1 / 2000, 1 / 4000)
#: a chunk larger than this (bytes, uncompressed) is treated as damaged rather than allocated.
MAX_CHUNK_BYTES = 1 << 30

# MCAP opcodes (spec "Records").
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_MESSAGE_INDEX, _CHUNK_INDEX, _ATTACHMENT, _ATTACHMENT_INDEX = 0x07, 0x08, 0x09, 0x0A
_STATISTICS, _METADATA, _METADATA_INDEX, _SUMMARY_OFFSET, _DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
_FOOTER_SIZE = 9 + 20  # opcode + length + summary_start + summary_offset_start + crc


class RecordingError(SensorError):
    """A file is not a navaid recording, is of a newer format version, or cannot be read."""


def is_mcap(path: Path) -> bool:
    """True when ``path`` is a file that starts with the MCAP magic."""
    try:
        with open(path, "rb") as f:
            return f.read(8) == MCAP_MAGIC
    except OSError:
        return False


# -- encoding ---------------------------------------------------------------------------------


def _ns(seconds: float) -> int:
    """Seconds → non-negative integer nanoseconds (MCAP times are unsigned)."""
    value = float(seconds)
    return max(0, int(round(value * 1e9))) if np.isfinite(value) else 0


def _encode_png(array: np.ndarray, compress_level: int) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(array).save(out, format="PNG", compress_level=compress_level)
    return out.getvalue()


def _encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(rgb).save(out, format="JPEG", quality=quality)
    return out.getvalue()


def _decode_image(data: bytes, shape: tuple[int, ...], mode: str) -> np.ndarray:
    """Decode PNG/JPEG bytes into an array of ``shape``; ValueError when they do not match."""
    from PIL import Image

    try:
        image = Image.open(io.BytesIO(data))
    except Image.DecompressionBombError as exc:
        raise ValueError(str(exc)) from None
    with image:
        if image.size != (shape[1], shape[0]):
            raise ValueError(f"image is {image.size[0]}×{image.size[1]}, the frame record says {shape[1]}×{shape[0]}")
        if mode == "RGB":
            array = np.asarray(image.convert("RGB"), dtype=np.uint8)
        else:
            if image.mode not in ("I;16", "I;16B", "I;16L", "I"):
                raise ValueError(f"depth PNG has mode {image.mode}, not 16-bit")
            array = np.asarray(image).astype(np.uint16)
    if array.shape != shape:
        raise ValueError(f"decoded shape {array.shape} differs from {shape}")
    return np.ascontiguousarray(array)


def _decode_f32(data: bytes, shape: tuple[int, ...]) -> np.ndarray:
    count = int(np.prod(shape)) if shape else 0
    if len(data) != 4 * count:
        raise ValueError(f"{len(data)} bytes for a float32 array of shape {shape}")
    return np.frombuffer(data, dtype="<f4").reshape(shape).astype(np.float32)


def _exact_scale(depth: np.ndarray, scale: float) -> np.ndarray | None:
    """Depth units (uint16) that reproduce ``depth`` bit for bit with ``scale``, or None."""
    s = np.float32(scale)
    with np.errstate(invalid="ignore", over="ignore"):
        units = np.rint(depth.astype(np.float64) / float(s))
    if not np.isfinite(units).all() or units.min(initial=0) < 0 or units.max(initial=0) > 65535:
        return None
    units16 = units.astype(np.uint16)
    back = units16.astype(np.float32) * s
    return units16 if np.array_equal(back.view(np.uint32), depth.view(np.uint32)) else None


def _tagged(value: Any) -> Any:
    """JSON data for ``/truth``: arrays as ``$ndarray``, non-string-keyed mappings as ``$dict``."""
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        return {"$ndarray": {"dtype": a.dtype.str, "shape": list(a.shape), "data": base64.b64encode(a.tobytes()).decode("ascii")}}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        if all(isinstance(k, str) for k in value):
            return {k: _tagged(v) for k, v in value.items()}
        return {"$dict": [[_tagged(k), _tagged(v)] for k, v in value.items()]}
    if isinstance(value, (list, tuple)):
        return [_tagged(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ValueError(f"cannot record a truth value of type {type(value).__name__}")


def _untagged(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {"$ndarray"}:
            spec = value["$ndarray"]
            raw = base64.b64decode(spec["data"], validate=True)
            dtype = np.dtype(spec["dtype"])
            if dtype.hasobject:
                raise ValueError("object arrays are not allowed")
            return np.frombuffer(raw, dtype=dtype).reshape([int(n) for n in spec["shape"]]).copy()
        if set(value) == {"$dict"}:
            return {_hashable(_untagged(k)): _untagged(v) for k, v in value["$dict"]}
        return {k: _untagged(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_untagged(v) for v in value]
    return value


def _hashable(key: Any) -> Any:
    return tuple(key) if isinstance(key, list) else key


def _intrinsics_json(intr: Intrinsics) -> dict[str, Any]:
    return {
        "width": int(intr.width),
        "height": int(intr.height),
        "fx": float(intr.fx),
        "fy": float(intr.fy),
        "cx": float(intr.cx),
        "cy": float(intr.cy),
        "distortion": [float(k) for k in intr.distortion],
    }


def _intrinsics_from_json(data: Mapping[str, Any]) -> Intrinsics:
    values = {k: float(data[k]) for k in ("fx", "fy", "cx", "cy")}
    width, height = int(data["width"]), int(data["height"])
    if width <= 0 or height <= 0:
        raise ValueError("intrinsics with a non-positive image size")
    return Intrinsics(width, height, distortion=tuple(float(k) for k in data.get("distortion", ())), **values)


# -- writing ----------------------------------------------------------------------------------


class RecordingWriter:
    """Writes frames into a new native recording (format in the module docstring).

    ``profile``: the resolved profile (plain dict) attached as ``profile.yaml``; ``color_format``
    ``png`` (lossless) or ``jpeg`` (``jpeg_quality`` 1–100); ``png_compress_level`` 0–9 (zlib);
    ``streams``: the frame fields the sensor provides (their channels are registered at the first
    frame; default: those of the first frame); ``source``: free text for the metadata record.
    Use as a context manager or call :meth:`close`; every frame is flushed to disk when written,
    so a crash leaves a readable (truncated) recording.
    """

    def __init__(
        self,
        path: str | Path,
        profile: Mapping[str, Any] | None = None,
        *,
        color_format: Literal["png", "jpeg"] = "png",
        jpeg_quality: int = 90,
        png_compress_level: int = 6,
        streams: tuple[str, ...] | list[str] | None = None,
        source: str = "",
    ):
        from mcap.writer import CompressionType, Writer

        if color_format not in ("png", "jpeg"):
            raise ValueError(f"color_format must be png or jpeg, not {color_format!r}")
        self.path = Path(path)
        self.profile = dict(profile) if profile is not None else None
        self.color_format = color_format
        self.jpeg_quality = int(jpeg_quality)
        self.png_compress_level = int(png_compress_level)
        self.streams = tuple(s for s in (streams or ()) if s in STREAM_TOPICS)
        self.source = source
        self.frames_written = 0
        self._channels: dict[str, int] = {}
        self._depth_scale: float | None = None
        self._started = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        # chunks are cut by flush() after each frame; the size limit only bounds a huge frame.
        self._mcap = Writer(self._file, chunk_size=1 << 28, compression=CompressionType.ZSTD)
        from . import __version__

        self._mcap.start(profile="navaid", library=f"navaid {__version__}")

    # -- preamble --------------------------------------------------------------------------
    def _preamble(self, frame: Frame | None) -> None:
        from . import __version__

        self._started = True
        streams = self.streams or tuple(s for s in STREAM_TOPICS if frame is not None and _has(frame, s))
        self.streams = streams
        self._mcap.add_metadata(
            "navaid",
            {
                "format": FORMAT,
                "format_version": str(FORMAT_VERSION),
                "navaid_version": __version__,
                "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                "streams": ",".join(streams),
                "source": self.source,
            },
        )
        now = _ns(_dt.datetime.now(_dt.timezone.utc).timestamp())
        if self.profile is not None:
            import yaml

            text = yaml.safe_dump(self.profile, sort_keys=False, allow_unicode=True)
            self._mcap.add_attachment(now, now, "profile.yaml", "application/yaml", text.encode("utf-8"))
        if frame is not None:
            data = json.dumps(_intrinsics_json(frame.intrinsics), indent=2).encode("utf-8")
            self._mcap.add_attachment(now, now, "intrinsics.json", "application/json", data)
            for name in streams:
                if name != "depth":  # the depth channel's scale is chosen from its first frame
                    self._channel(STREAM_TOPICS[name])
        self._channel(FRAME_TOPIC)

    def _channel(self, topic: str, metadata: dict[str, str] | None = None) -> int:
        if topic not in self._channels:
            meta = dict(metadata or {})
            if topic == "/color":
                meta.setdefault("format", self.color_format)
            self._channels[topic] = self._mcap.register_channel(topic, _ENCODING[topic], 0, meta)
        return self._channels[topic]

    def _depth_channel(self, depth: np.ndarray) -> int:
        if "/depth" not in self._channels:
            hint = None
            if self.profile is not None:
                sensor = self.profile.get("sensor") or {}
                hint = sensor.get("depth_scale") if isinstance(sensor, Mapping) else None
            candidates = ([float(hint)] if isinstance(hint, (int, float)) and hint > 0 else []) + list(DEPTH_SCALES)
            self._depth_scale = next((s for s in candidates if _exact_scale(depth, s) is not None), None)
            scale_text = repr(float(np.float32(self._depth_scale))) if self._depth_scale is not None else ""
            self._channel("/depth", {"depth_scale": scale_text, "unit": "m"})
        return self._channels["/depth"]

    # -- frames ----------------------------------------------------------------------------
    def write(self, frame: Frame, log_time: float | None = None) -> None:
        """Append one frame (its own chunk, flushed). ``log_time`` (s) defaults to the frame's
        receive time. Raises ValueError for arrays of the wrong type or shape."""
        if not self._started:
            self._preamble(frame)
        publish = _ns(frame.timestamp)
        logged = _ns(frame.receive_time if log_time is None else log_time)
        seq = int(frame.index) & 0xFFFFFFFF
        streams: dict[str, dict[str, Any]] = {}

        def put(topic: str, data: bytes, channel: int | None = None) -> None:
            self._mcap.add_message(
                channel if channel is not None else self._channel(topic), logged, data, publish, seq
            )

        if frame.color is not None:
            color = np.asarray(frame.color)
            if color.dtype != np.uint8 or color.ndim != 3 or color.shape[2] != 3:
                raise ValueError(f"color must be H×W×3 uint8, got {color.dtype} {color.shape}")
            data = (
                _encode_png(np.ascontiguousarray(color), self.png_compress_level)
                if self.color_format == "png"
                else _encode_jpeg(np.ascontiguousarray(color), self.jpeg_quality)
            )
            put("/color", data)
            streams["color"] = {"encoding": self.color_format, "shape": list(color.shape)}
        if frame.depth is not None:
            depth = np.ascontiguousarray(frame.depth, dtype=np.float32)
            if depth.ndim != 2:
                raise ValueError(f"depth must be H×W, got shape {depth.shape}")
            channel = self._depth_channel(depth)
            units = _exact_scale(depth, self._depth_scale) if self._depth_scale is not None else None
            if units is not None:
                put("/depth", _encode_png(units, self.png_compress_level), channel)
                streams["depth"] = {"encoding": "png16", "shape": list(depth.shape)}
            else:
                put("/depth", depth.astype("<f4").tobytes(), channel)
                streams["depth"] = {"encoding": "f32le", "shape": list(depth.shape)}
        for name, ndim in (("amplitude", 2), ("confidence", 2), ("points", 3)):
            value = getattr(frame, name)
            if value is None:
                continue
            array = np.ascontiguousarray(value, dtype="<f4")
            if array.ndim != ndim or (name == "points" and array.shape[2] != 3):
                raise ValueError(f"{name} has shape {array.shape}")
            put(STREAM_TOPICS[name], array.tobytes())
            streams[name] = {"encoding": "f32le", "shape": list(array.shape)}
        if frame.imu:
            samples = [
                {
                    "t": float(s.timestamp),
                    "gyro": None if s.gyro is None else [float(v) for v in s.gyro],
                    "accel": None if s.accel is None else [float(v) for v in s.accel],
                }
                for s in frame.imu
            ]
            put("/imu", json.dumps(samples).encode("utf-8"))
            streams["imu"] = {"encoding": "json"}
        if frame.ground_truth_pose is not None:
            pose = np.asarray(frame.ground_truth_pose, dtype=np.float64)
            if pose.shape != (4, 4):
                raise ValueError(f"ground_truth_pose must be 4×4, got {pose.shape}")
            put("/ground_truth_pose", json.dumps(pose.tolist()).encode("utf-8"))
            streams["ground_truth_pose"] = {"encoding": "json"}
        if frame.truth is not None:
            put("/truth", json.dumps(_tagged(frame.truth)).encode("utf-8"))
            streams["truth"] = {"encoding": "navaid-json"}
        record = {
            "index": int(frame.index),
            "timestamp": float(frame.timestamp),
            "receive_time": float(frame.receive_time if log_time is None else log_time),
            "intrinsics": _intrinsics_json(frame.intrinsics),
            "streams": streams,
        }
        put(FRAME_TOPIC, json.dumps(record).encode("utf-8"))
        self._mcap.flush()
        self.frames_written += 1

    def close(self) -> None:
        """Write the summary and footer and close the file (idempotent)."""
        if self._file.closed:
            return
        try:
            if not self._started:
                self._preamble(None)
            self._mcap.finish()
        finally:
            self._file.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _has(frame: Frame, name: str) -> bool:
    value = getattr(frame, name)
    return value is not None and not (isinstance(value, list) and not value)


class RecorderConfig(PluginConfig):
    """Settings of :class:`RecordingOutput`."""

    path: str = Field(description="the .mcap file to write (overwritten)")
    color_format: Literal["png", "jpeg"] = Field(
        "png", description="colour encoding: png (lossless) or jpeg (lossy, about 8× smaller); depth is always lossless"
    )
    jpeg_quality: int = Field(90, ge=1, le=100, description="JPEG quality, 1–100 (only for color_format jpeg)")


class RecordingOutput(Output):
    """Output that writes every state's frame into a native recording (``navaid record``).

    Built directly (``RecordingOutput(path, profile=resolved_profile_dict)``), not from a
    profile. ``streams`` are the sensor's ``provides``. ``frames_written`` counts frames on disk.
    Encoding takes a few tens of milliseconds per frame with PNG colour (about 1 ms with JPEG):
    in realtime mode, frames that arrive meanwhile are dropped by the scheduler and counted in
    report.json ``dropped_by_output``.
    """

    name: ClassVar[str] = "recorder"
    Config: ClassVar[type[PluginConfig]] = RecorderConfig

    def __init__(
        self,
        path: str | Path,
        profile: Mapping[str, Any] | None = None,
        *,
        color_format: Literal["png", "jpeg"] = "png",
        jpeg_quality: int = 90,
        streams: tuple[str, ...] | None = None,
        context: RunContext | None = None,
    ):
        super().__init__(RecorderConfig(path=str(path), color_format=color_format, jpeg_quality=jpeg_quality), context)
        self.profile = profile
        self.streams = streams
        self._writer: RecordingWriter | None = None

    @property
    def frames_written(self) -> int:
        return self._writer.frames_written if self._writer is not None else 0

    def open(self) -> None:
        source = ""
        if self.profile is not None:
            source = f"navaid record of profile {self.profile.get('name', '?')!r}"
        self._writer = RecordingWriter(
            self.config.path,
            self.profile,
            color_format=self.config.color_format,
            jpeg_quality=self.config.jpeg_quality,
            streams=self.streams,
            source=source,
        )

    def emit(self, state: State) -> None:
        if self._writer is None:
            raise RuntimeError("the recorder was not opened")
        self._writer.write(state.frame)

    def finish(self) -> dict[str, Any]:
        return {"path": self.config.path, "frames_written": self.frames_written}

    def _close(self) -> None:
        if self._writer is not None:
            self._writer.close()


def convert_recording(
    source: str | Path,
    dest: str | Path,
    start: int = 0,
    max_frames: int | None = None,
    color_format: Literal["png", "jpeg"] = "png",
    jpeg_quality: int = 90,
) -> int:
    """Convert any recording the ``recording`` sensor reads (TUM folder, image folder, SR4000
    export, MCAP) into a native recording; returns the number of frames written.

    Frames ``start`` … ``start + max_frames − 1`` are converted; the log time of each message is
    its capture time. Raises :class:`~navaid.plugin.SensorError` when the source cannot be read,
    :class:`~navaid.profile.ProfileError` / LookupError when the ``recording`` sensor is not
    installed, ValueError for bad arguments; a partly written ``dest`` is removed on failure.
    """
    from .pipeline import Pipeline
    from .profile import profile_from_dict
    from .registry import get_registry

    source, dest = Path(source), Path(dest)
    if dest.exists() and source.exists() and dest.resolve() == source.resolve():
        raise ValueError("the destination is the source")
    registry = get_registry()
    profile = profile_from_dict(
        {"name": f"convert-{source.name}", "sensor": {"plugin": "recording", "path": str(source), "start": start}},
        registry,
        source="navaid convert",
    )
    sensor = Pipeline.build(profile, registry).sensor
    written = 0
    try:
        sensor.open()
        with RecordingWriter(
            dest,
            profile.to_dict(),
            color_format=color_format,
            jpeg_quality=jpeg_quality,
            streams=tuple(sensor.provides),
            source=f"navaid convert {source}",
        ) as writer:
            while max_frames is None or writer.frames_written < max_frames:
                frame = sensor.read()
                if frame is None:
                    break
                writer.write(frame, log_time=frame.timestamp)
            written = writer.frames_written
        stats = dict(sensor.stats())
    except BaseException:
        dest.unlink(missing_ok=True)
        raise
    finally:
        sensor.close()
    if stats.get("corrupt_frames"):
        log.warning("%s: %d corrupt frames were skipped", source, stats["corrupt_frames"])
    if stats.get("lost"):
        log.warning("%s: %s", source, stats["lost"])
    return written


# -- reading ----------------------------------------------------------------------------------


class _Damaged(Exception):
    """A record or chunk could not be decoded (internal: counted, never raised to callers)."""


def _stream(body: bytes):
    from mcap.data_stream import ReadDataStream

    return ReadDataStream(io.BytesIO(body))


def _parse(opcode: int, body: bytes):
    """Decode one record body with the mcap library's record classes; _Damaged on failure."""
    from mcap import records as r

    readers = {
        _CHANNEL: r.Channel.read,
        _SCHEMA: r.Schema.read,
        _METADATA: r.Metadata.read,
        _ATTACHMENT: r.Attachment.read,
        _CHUNK: r.Chunk.read,
        _CHUNK_INDEX: r.ChunkIndex.read,
        _FOOTER: r.Footer.read,
    }
    try:
        if opcode == _MESSAGE:
            if len(body) < 22:
                raise _Damaged("message record shorter than its fixed fields")
            return r.Message.read(_stream(body), len(body))
        return readers[opcode](_stream(body))
    except _Damaged:
        raise
    except Exception as exc:  # noqa: BLE001 - any decoding failure of damaged bytes
        raise _Damaged(f"record 0x{opcode:02x}: {type(exc).__name__}: {exc}") from None


def _split_records(data: bytes) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of the records inside a chunk; _Damaged when the framing is broken."""
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < 9:
            raise _Damaged("chunk ends inside a record header")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if length > end - pos - 9:
            raise _Damaged("a record runs past the end of its chunk")
        yield opcode, data[pos + 9 : pos + 9 + length]
        pos += 9 + length


def _decompress(chunk) -> bytes:
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise _Damaged(f"chunk claims {size} uncompressed bytes")
    try:
        if chunk.compression == "":
            data = chunk.data
        elif chunk.compression == "zstd":
            import zstandard

            data = zstandard.ZstdDecompressor().decompressobj().decompress(chunk.data)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size)
        else:
            raise _Damaged(f"unknown chunk compression {chunk.compression!r}")
    except _Damaged:
        raise
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 errors on damaged bytes
        raise _Damaged(f"chunk decompression failed: {exc}") from None
    if len(data) != size:
        raise _Damaged(f"chunk decompressed to {len(data)} bytes, its header says {size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise _Damaged("chunk CRC mismatch")
    return data


@dataclass
class _Break:
    """Where the linear walk over the top-level records stopped early."""

    offset: int  # start of the record that could not be read
    reason: str  # "truncated" (ends inside a record), "unfinished" (ends between records), "damaged"
    declared: int = 0  # the broken record's declared size including its header (bytes)
    after_data_end: bool = False


@dataclass
class _ChunkRef:
    offset: int  # of the record (opcode byte)
    length: int  # of the whole record
    from_index: bool = False


class RecordingReader:
    """Reads a native recording, tolerating truncation and damage (see the module docstring).

    Opening walks the record framing (no decompression). Attributes: ``metadata`` (the ``navaid``
    metadata record), ``attachments`` (name → bytes), ``streams`` (frame fields recorded),
    ``expected_frames``; while or after iterating :meth:`frames`: ``frames_read``,
    ``corrupt_frames`` and :attr:`lost`. Raises :class:`RecordingError` when the file cannot be
    opened, is not MCAP, is not a navaid recording, or has a newer format version.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._file = open(self.path, "rb")
            self.size = self.path.stat().st_size
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot open the recording: {exc}") from None
        self.metadata: dict[str, str] = {}
        self.attachments: dict[str, bytes] = {}
        self.channels: dict[int, Any] = {}
        self.chunks: list[_ChunkRef] = []
        self.frames_read = 0
        self.corrupt_frames = 0
        self.damage: list[str] = []
        self._break: _Break | None = None
        self._resumed_at: int | None = None
        self._last_index: int | None = None
        try:
            self._scan()
        except (_Damaged, OSError) as exc:
            self._file.close()
            raise RecordingError(f"{self.path}: cannot read the recording: {exc}") from None
        except BaseException:
            self._file.close()
            raise
        self.expected_frames = len(self.chunks)
        version = self.metadata.get("format_version", "")
        if version and not (version.isdecimal() and int(version) <= FORMAT_VERSION):
            self._file.close()
            raise RecordingError(
                f"{self.path}: recording format version {version!r} is newer than this navaid reads ({FORMAT_VERSION})"
            )
        if not self.metadata and self._break is None and not any(c.topic == FRAME_TOPIC for c in self.channels.values()):
            self._file.close()
            raise RecordingError(f"{self.path}: an MCAP file but not a navaid recording (no `navaid` metadata, no /frame channel)")

    # -- scan ------------------------------------------------------------------------------
    def _read_at(self, offset: int, length: int) -> bytes:
        self._file.seek(offset)
        data = self._file.read(length)
        if len(data) != length:
            raise _Damaged("short read")
        return data

    def _scan(self) -> None:
        if self._file.read(8) != MCAP_MAGIC:
            raise RecordingError(f"{self.path}: not an MCAP file (bad magic bytes)")
        pos, data_end = 8, False
        top_channels: list[tuple[int, Any]] = []  # (offset, record): trusted once the summary checks out
        while True:
            if pos == self.size:
                self._break = _Break(pos, "unfinished", after_data_end=data_end)
                break
            if self.size - pos < 9:
                self._break = _Break(pos, "truncated", 0, data_end)
                break
            opcode, length = struct.unpack("<BQ", self._read_at(pos, 9))
            if not _HEADER <= opcode <= _DATA_END:
                self._break = _Break(pos, "damaged", 0, data_end)
                break
            if length > self.size - pos - 9:
                self._break = _Break(pos, "truncated", 9 + length, data_end)
                break
            if opcode == _CHUNK:
                self.chunks.append(_ChunkRef(pos, 9 + length))
            elif opcode in (_CHANNEL, _METADATA, _ATTACHMENT, _FOOTER):
                body = self._read_at(pos + 9, length)
                try:
                    record = _parse(opcode, body)
                except _Damaged as exc:
                    if opcode == _FOOTER:
                        self._break = _Break(pos, "damaged", 9 + length, data_end)
                        break
                    self.damage.append(f"byte {pos}: {exc}")
                else:
                    if opcode == _CHANNEL:
                        top_channels.append((pos, record))
                    elif opcode == _FOOTER:
                        self._drop_unverified_summary(record, pos, body, top_channels)
                    else:
                        self._keep(opcode, record, body)
                if opcode == _FOOTER:
                    if self._read_at(pos + 9 + length, min(8, self.size - pos - 9 - length)) != MCAP_MAGIC:
                        self._break = _Break(pos + 9 + length, "damaged", 8, True)
                    break
            elif opcode == _DATA_END:
                data_end = True
            pos += 9 + length
        for _, record in top_channels:
            self._keep(_CHANNEL, record, b"")
        if self._break is not None and not self._break.after_data_end:
            self._resume_from_summary(self._break.offset)

    def _drop_unverified_summary(self, footer: Any, pos: int, body: bytes, top_channels: list) -> None:
        """Forget the summary's channel records when the footer's summary CRC does not match."""
        start = footer.summary_start
        if not footer.summary_crc or not 8 <= start <= pos:
            return
        crc = zlib.crc32(struct.pack("<BQ", _FOOTER, len(body)) + body[:-4], zlib.crc32(self._read_at(start, pos - start)))
        if crc != footer.summary_crc:
            self.damage.append(f"summary at byte {start}: CRC mismatch (its channel records are ignored)")
            top_channels[:] = [(p, r) for p, r in top_channels if p < start]

    def _keep(self, opcode: int, record: Any, body: bytes) -> None:
        if opcode == _CHANNEL:
            self.channels[record.id] = record
        elif opcode == _METADATA and record.name == "navaid":
            self.metadata = dict(record.metadata)
        elif opcode == _ATTACHMENT:
            crc = struct.unpack_from("<I", body, len(body) - 4)[0] if len(body) >= 4 else 0
            if crc and zlib.crc32(body[:-4]) != crc:
                self.damage.append(f"attachment {record.name!r}: CRC mismatch (ignored)")
            else:
                self.attachments[record.name] = record.data

    def _resume_from_summary(self, broken_at: int) -> None:
        """After a framing break, take the chunks after it from the summary's chunk index."""
        if self.size < 8 + _FOOTER_SIZE + 8:
            return
        try:
            tail = self._read_at(self.size - _FOOTER_SIZE - 8, _FOOTER_SIZE + 8)
            if tail[-8:] != MCAP_MAGIC or tail[0] != _FOOTER:
                return
            footer = _parse(_FOOTER, tail[9:_FOOTER_SIZE])
            start, end = footer.summary_start, self.size - _FOOTER_SIZE - 8
            if not broken_at < start < end:
                return
            summary = self._read_at(start, end - start)
            if footer.summary_crc:
                crc = zlib.crc32(tail[:_FOOTER_SIZE - 4], zlib.crc32(summary))
                if crc != footer.summary_crc:
                    return
            indexed = []
            for opcode, body in _split_records(summary):
                if opcode == _CHUNK_INDEX:
                    index = _parse(opcode, body)
                    indexed.append(_ChunkRef(index.chunk_start_offset, index.chunk_length, True))
                elif opcode == _CHANNEL:
                    self._keep(opcode, _parse(opcode, body), b"")
        except _Damaged:
            return
        lengths = {c.offset: c.length for c in indexed if c.offset + c.length <= start}
        for ref in self.chunks:  # the index is right where a damaged length misled the walk
            ref.length = lengths.get(ref.offset, ref.length)
        known = {c.offset for c in self.chunks}
        later = [c for c in indexed if c.offset >= broken_at and c.offset not in known and c.offset + c.length <= start]
        if later:
            later.sort(key=lambda c: c.offset)
            self._resumed_at = later[0].offset
            self.chunks += later

    # -- frames ----------------------------------------------------------------------------
    @property
    def streams(self) -> tuple[str, ...]:
        """Frame fields in the recording: the metadata's ``streams`` plus every channel seen."""
        named = [s for s in self.metadata.get("streams", "").split(",") if s in STREAM_TOPICS]
        topics = {c.topic for c in self.channels.values()}
        named += [s for s, t in STREAM_TOPICS.items() if t in topics and s not in named]
        return tuple(s for s in STREAM_TOPICS if s in named)

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The ``intrinsics.json`` attachment, or None when absent or unreadable."""
        try:
            return _intrinsics_from_json(json.loads(self.attachments["intrinsics.json"]))
        except (KeyError, ValueError, TypeError):
            return None

    @property
    def profile(self) -> dict[str, Any] | None:
        """The ``profile.yaml`` attachment as plain data, or None when absent or unreadable."""
        import yaml

        try:
            data = yaml.safe_load(self.attachments["profile.yaml"].decode("utf-8"))
        except (KeyError, UnicodeDecodeError, yaml.YAMLError):
            return None
        return data if isinstance(data, dict) else None

    def frames(self) -> Iterator[Frame]:
        """The whole frames in order (``index`` 0, 1, ... as delivered); damaged ones are
        skipped and counted in ``corrupt_frames``."""
        pending: dict[int, dict[str, Any]] = {}
        for ref in self.chunks:
            try:
                chunk = _parse(_CHUNK, self._read_at(ref.offset + 9, ref.length - 9))
                records = list(_split_records(_decompress(chunk)))
                messages = []
                for opcode, body in records:
                    if opcode == _CHANNEL:
                        self._keep(opcode, _parse(opcode, body), b"")
                    elif opcode == _MESSAGE:
                        messages.append(_parse(opcode, body))
            except _Damaged as exc:
                self.corrupt_frames += 1
                self.damage.append(f"chunk at byte {ref.offset}: {exc}")
                continue
            except OSError as exc:
                raise RecordingError(f"{self.path}: read error: {exc}") from None
            for message in messages:
                channel = self.channels.get(message.channel_id)
                if channel is None:
                    pending.setdefault(message.sequence, {})["?"] = (None, message)
                    continue
                if channel.topic != FRAME_TOPIC:
                    pending.setdefault(message.sequence, {})[channel.topic] = (channel, message)
                    continue
                parts = pending.pop(message.sequence, {})
                for seq in [s for s in pending if s < message.sequence]:  # never completed
                    del pending[seq]
                    self.corrupt_frames += 1
                try:
                    frame = self._assemble(message, parts)
                except (_Damaged, ValueError, TypeError, KeyError, OverflowError, OSError, SyntaxError, struct.error) as exc:
                    # Pillow raises OSError/SyntaxError/ValueError on damaged images
                    self.corrupt_frames += 1
                    self.damage.append(f"frame {message.sequence}: {type(exc).__name__}: {exc}")
                    continue
                self._last_index = message.sequence
                self.frames_read += 1
                yield frame
        self.corrupt_frames += len(pending)

    def _assemble(self, frame_message: Any, parts: dict[str, Any]) -> Frame:
        record = json.loads(frame_message.data.decode("utf-8"))
        if not isinstance(record, dict) or not isinstance(record.get("streams"), dict):
            raise ValueError("frame record is not an object with `streams`")
        timestamp = float(record["timestamp"])
        receive_time = float(record.get("receive_time", 0.0))
        frame = Frame(
            index=self.frames_read,
            timestamp=timestamp,
            receive_time=receive_time,
            intrinsics=_intrinsics_from_json(record["intrinsics"]),
        )
        for name, spec in record["streams"].items():
            topic = STREAM_TOPICS.get(name)
            if topic is None or not isinstance(spec, dict):
                raise ValueError(f"unknown stream {name!r}")
            if topic not in parts:
                raise ValueError(f"stream {name} is missing")
            channel, message = parts[topic]
            setattr(frame, name, self._decode(name, spec, message.data, channel.metadata))
        return frame

    def _decode(self, name: str, spec: dict[str, Any], data: bytes, channel_metadata: Mapping[str, str]) -> Any:
        encoding = spec.get("encoding")
        shape = tuple(int(n) for n in spec.get("shape", ()))
        if name == "color":
            if encoding not in ("png", "jpeg") or len(shape) != 3 or shape[2] != 3:
                raise ValueError(f"colour encoding {encoding!r} shape {shape}")
            return _decode_image(data, shape, "RGB")
        if name == "depth":
            if len(shape) != 2:
                raise ValueError(f"depth shape {shape}")
            if encoding == "f32le":
                return _decode_f32(data, shape)
            if encoding != "png16":
                raise ValueError(f"depth encoding {encoding!r}")
            scale = np.float32(float(channel_metadata["depth_scale"]))
            return _decode_image(data, shape, "I;16").astype(np.float32) * scale
        if name in ("amplitude", "confidence", "points"):
            if encoding != "f32le":
                raise ValueError(f"{name} encoding {encoding!r}")
            return _decode_f32(data, shape)
        value = json.loads(data.decode("utf-8"))
        if name == "imu":
            return [
                ImuSample(
                    float(s["t"]),
                    gyro=None if s.get("gyro") is None else tuple(float(v) for v in s["gyro"]),
                    accel=None if s.get("accel") is None else tuple(float(v) for v in s["accel"]),
                )
                for s in value
            ]
        if name == "ground_truth_pose":
            pose = np.asarray(value, dtype=np.float64)
            if pose.shape != (4, 4):
                raise ValueError(f"ground_truth_pose shape {pose.shape}")
            return pose
        truth = _untagged(value)
        if not isinstance(truth, dict):
            raise ValueError("truth is not a mapping")
        return truth

    @property
    def lost(self) -> str:
        """What a truncated or damaged file lost, in bytes and frames ("" when it is intact)."""
        b = self._break
        if b is None:
            return ""
        after = f"after frame {self._last_index} (the last whole frame)" if self._last_index is not None else "before the first frame"
        if b.after_data_end:
            return (
                f"the summary after the frame data is {'cut off' if b.reason != 'damaged' else 'damaged'} "
                f"at byte {b.offset} of {self.size}; no frame data was lost"
            )
        if self._resumed_at is not None:
            return (
                f"the record framing is damaged at byte {b.offset} of {self.size}; "
                f"reading resumed at byte {self._resumed_at} from the file's chunk index "
                f"({self.corrupt_frames} frame(s) unreadable)"
            )
        if b.reason == "unfinished":
            return (
                f"the recording ends at byte {self.size} without its summary (the writer "
                f"did not finish): frames {after} were never written or were cut off at a frame boundary"
            )
        partial = self.size - b.offset
        what = (
            f"a partial record ({partial} of its {b.declared} bytes)"
            if b.reason == "truncated" and b.declared
            else f"{partial} unreadable bytes"
        )
        if b.reason == "truncated":
            frames = "at least 1 frame lost (the partial one)"
        elif self.chunks:
            mean = sum(c.length for c in self.chunks) / len(self.chunks)
            frames = f"about {max(1, round(partial / mean))} frame(s) lost (at the mean frame size of {mean:.0f} bytes)"
        else:
            frames = "an unknown number of frames lost"
        return (
            f"{'truncated' if b.reason == 'truncated' else 'damaged'} at byte {b.offset} of "
            f"{self.size}: {what} {after} could not be read; {frames}"
        )

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
