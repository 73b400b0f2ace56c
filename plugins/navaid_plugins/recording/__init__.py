"""Sensor plugin ``recording``: replays recorded files.

Formats (``format: auto`` detects them from the path):

* ``tum``: a TUM RGB-D folder (rgb.txt, depth.txt, optional groundtruth.txt, accelerometer.txt);
* ``images``: a folder of colour/depth image pairs with intrinsics and depth scale in the config;
* ``mcap``: navaid's native recording (see :mod:`navaid.recording`);
* ``sr4000``: SwissRanger SR4000 exports (MESA ASCII frames, binary ``.bdat`` dumps).

Each format lives in its own module of this package exposing ``detect(path) -> bool`` and
``open_source(path, config) -> FrameSource`` (see :class:`FrameSource`).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Iterator, Literal, Protocol

from pydantic import Field

from navaid import Frame, PluginConfig, Sensor, SensorError, hookimpl

__all__ = ["RecordingSensor", "RecordingConfig", "FrameSource", "FORMATS"]

#: format name → module of this package implementing it, in detection order.
FORMATS: dict[str, str] = {
    "mcap": "mcap_file",
    "tum": "tum",
    "sr4000": "sr4000",
    "images": "image_folder",
}


class FrameSource(Protocol):
    """What a format module's ``open_source`` returns.

    ``provides``: the frame fields its frames carry; ``expected_frames``: how many frames it holds
    (None when unknown); iterating yields frames in order (``index`` from 0); ``corrupt_frames``:
    frames skipped because they could not be decoded; ``lost``: a sentence saying how much of a
    truncated file was lost ("" when nothing was); ``close()`` releases files.
    """

    provides: tuple[str, ...]
    expected_frames: int | None
    corrupt_frames: int
    lost: str

    def __iter__(self) -> Iterator[Frame]: ...

    def close(self) -> None: ...


class IntrinsicsConfig(PluginConfig):
    """Pinhole intrinsics of the recorded camera (pixels)."""

    width: int = Field(gt=0, description="image width (px)")
    height: int = Field(gt=0, description="image height (px)")
    fx: float = Field(gt=0, description="focal length x (px)")
    fy: float = Field(gt=0, description="focal length y (px)")
    cx: float = Field(description="principal point x (px)")
    cy: float = Field(description="principal point y (px)")


class RecordingConfig(PluginConfig):
    path: str = Field(description="recording to replay: a folder (TUM, image pairs, SR4000 export) or a .mcap/.bdat file")
    format: Literal["auto", "tum", "images", "mcap", "sr4000"] = Field(
        "auto", description="file format; auto detects it from the path"
    )
    intrinsics: IntrinsicsConfig | None = Field(
        None,
        description="camera intrinsics (px); default: from the recording (MCAP), the TUM fr1/fr2/fr3 "
        "name, or the format's own defaults",
    )
    depth_scale: float | None = Field(
        None,
        gt=0,
        description="metres per depth-image unit (TUM: 1/5000; RealSense/Structure: 1/1000); "
        "default: the format's own",
    )
    start: int = Field(0, ge=0, description="skip this many frames at the start")
    step: int = Field(1, ge=1, description="replay every step-th frame")


class RecordingSensor(Sensor):
    """Replays TUM RGB-D folders, image-pair folders, native MCAP recordings and SR4000 exports.

    Corrupt frames are skipped and counted (report.json ``sensor.corrupt_frames``); a truncated
    file replays up to its last whole frame and says how much was lost.
    """

    name = "recording"
    Config = RecordingConfig
    live = False

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.path = Path(self.config.path).expanduser()
        if not self.path.exists():
            where = "" if self.path.is_absolute() else f" (relative paths start in the working directory, {Path.cwd()})"
            raise SensorError(f"recording {self.path} does not exist{where}")
        self.format = self.config.format if self.config.format != "auto" else detect_format(self.path)
        self._module = _format_module(self.format)
        self._source: FrameSource | None = None
        self._iter: Iterator[Frame] | None = None
        self._served = 0
        self._source = self._module.open_source(self.path, self.config)
        self.provides = tuple(self._source.provides)

    def expected_frames(self) -> int | None:
        n = self._source.expected_frames if self._source is not None else None
        if n is None:
            return None
        n = max(0, n - self.config.start)
        return (n + self.config.step - 1) // self.config.step

    def read(self) -> Frame | None:
        if self._iter is None:
            self._iter = iter(self._source)
            for _ in range(self.config.start):
                if next(self._iter, None) is None:
                    return None
        frame = next(self._iter, None)
        for _ in range(self.config.step - 1):
            if frame is None:
                break
            if next(self._iter, None) is None:
                break
        if frame is None:
            if self._source.lost:
                self.log.warning("%s: %s", self.path, self._source.lost)
            if self._source.corrupt_frames:
                self.log.warning("%s: %d corrupt frames were skipped", self.path, self._source.corrupt_frames)
            return None
        frame.index = self._served
        self._served += 1
        return frame

    def stats(self) -> dict:
        src = self._source
        return {
            "format": self.format,
            "path": str(self.path),
            "corrupt_frames": src.corrupt_frames if src is not None else 0,
            "lost": src.lost if src is not None else "",
        }

    def _close(self) -> None:
        if self._source is not None:
            self._source.close()


def _format_module(name: str):
    try:
        return importlib.import_module(f"{__name__}.{FORMATS[name]}")
    except ImportError as exc:
        raise SensorError(f"recording format {name!r} is unavailable: {exc}") from exc


def detect_format(path: Path) -> str:
    """The first format whose module recognises ``path``; SensorError listing them otherwise."""
    for name in FORMATS:
        try:
            module = _format_module(name)
        except SensorError:
            continue
        if module.detect(path):
            return name
    raise SensorError(
        f"{path}: not a recording navaid can read (formats: {', '.join(FORMATS)}; "
        "a TUM folder has rgb.txt and depth.txt, an image folder colour/depth pairs, "
        "a native recording ends in .mcap)"
    )


@hookimpl
def navaid_register_plugins(register):
    register(RecordingSensor)
