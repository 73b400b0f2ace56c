"""File sinks for rendered images: numbered PNG frames and MP4 video (imageio + ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio.v2 as imageio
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
    """An H.264 MP4 (yuv420p, so players and browsers open it) at ``fps`` frames/s; the writer
    opens on the first frame, whose size all later frames must have."""

    def __init__(self, path: Path, fps: float):
        self.path = Path(path)
        self.fps = fps
        self._writer = None
        self.written = 0

    def write(self, image: np.ndarray, index: int) -> None:
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio.get_writer(
                str(self.path), fps=self.fps, codec="libx264", quality=8, pixelformat="yuv420p", macro_block_size=2
            )
        self._writer.append_data(_rgb(image))
        self.written += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
