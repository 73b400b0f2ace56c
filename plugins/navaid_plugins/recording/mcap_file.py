"""navaid's native recordings (MCAP; the format is documented in :mod:`navaid.recording`).

Streams, timestamps and intrinsics come from the file; ``intrinsics:`` in the sensor config
replaces the recorded ones (e.g. a better calibration). Depth is stored in metres, so
``depth_scale`` does not apply. Damaged frames are skipped and counted; a truncated file replays
up to its last whole frame and ``lost`` says how much was lost.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Iterator

from navaid import Frame, Intrinsics, SensorError
from navaid.recording import RecordingReader, is_mcap

__all__ = ["detect", "open_source", "McapSource"]


def detect(path: Path) -> bool:
    """A file named ``*.mcap`` or starting with the MCAP magic."""
    return path.is_file() and (path.suffix.lower() == ".mcap" or is_mcap(path))


class McapSource:
    """Frames of one native recording (a :class:`~navaid_plugins.recording.FrameSource`)."""

    def __init__(self, path: Path, config):
        if config.depth_scale is not None:
            raise SensorError(f"{path}: `depth_scale` does not apply to MCAP recordings (their depth is in metres)")
        self.reader = RecordingReader(path)
        self.intrinsics: Intrinsics | None = None
        if config.intrinsics is not None:
            c = config.intrinsics
            self.intrinsics = Intrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
        self.provides = self.reader.streams
        self.expected_frames = self.reader.expected_frames

    @property
    def corrupt_frames(self) -> int:
        return self.reader.corrupt_frames

    @property
    def lost(self) -> str:
        return self.reader.lost

    def __iter__(self) -> Iterator[Frame]:
        for frame in self.reader.frames():
            if self.intrinsics is not None:
                frame = dataclasses.replace(frame, intrinsics=self.intrinsics)
            yield frame

    def close(self) -> None:
        self.reader.close()


def open_source(path: Path, config) -> McapSource:
    return McapSource(path, config)
