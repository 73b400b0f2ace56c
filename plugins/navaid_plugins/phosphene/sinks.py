"""File sinks for rendered images: numbered PNG frames and MP4 video (imageio + ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

__all__ = ["PngFrames", "Mp4Video"]


def _rgb(image: np.ndarray) -> np.ndarray:
    return np.repeat(image[:, :, None], 3, axis=2) if image.ndim == 2 else image


class PngFrames:
    """Writes each image as ``folder/NNNNNN.png`` (frame index, zero-padded)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.written = 0

    def write(self, image: np.ndarray, index: int) -> None:
        bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
        cv2.imwrite(str(self.folder / f"{index:06d}.png"), bgr)
        self.written += 1

    def close(self) -> None:
        """Nothing to flush: every frame is a complete file."""


class Mp4Video:
    """An H.264 MP4 (yuv420p, so players and browsers open it) at ``fps`` frames/s. With ``size``
    ((height, width) px) the encoder (an ffmpeg process) starts now, so the first frame is not
    late; without, it starts on the first frame. Every frame must have that size."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int] | None = None):
        self.path = Path(path)
        self.fps = fps
        self._writer = None
        self._size: tuple[int, int] | None = None
        self.written = 0
        if size is not None:
            self._start(size)

    def _start(self, size: tuple[int, int]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        height, width = size
        self._writer = imageio_ffmpeg.write_frames(
            str(self.path), (width, height), fps=self.fps, codec="libx264", quality=8,
            pix_fmt_out="yuv420p", macro_block_size=2,
        )
        self._writer.send(None)  # starts ffmpeg
        self._size = (height, width)

    def write(self, image: np.ndarray, index: int) -> None:
        if self._writer is None:
            self._start(image.shape[:2])
        if image.shape[:2] != self._size:
            raise ValueError(f"{self.path.name}: a {image.shape[1]}x{image.shape[0]} px frame in a {self._size[1]}x{self._size[0]} px video")
        self._writer.send(np.ascontiguousarray(_rgb(image), dtype=np.uint8))
        self.written += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
