"""Folders of colour/depth image pairs (single real frames, 7-Scenes-style sequences).

Recognised layouts, paired by the name part they share:

* ``frame-000000.color.png`` + ``frame-000000.depth.png`` (7-Scenes, vReLoc);
* ``c_216.png`` + ``d_216.png`` (Structure Sensor exports);
* ``color/NAME.png`` + ``depth/NAME.png`` (Open3D / Redwood, ICL-NUIM).

Depth is 16-bit PNG; ``depth_scale`` (m per unit, default 1/1000) and ``intrinsics`` come from the
config. A ``*.pose.txt`` beside a frame (4×4, commas or spaces, camera-to-world) becomes its
``ground_truth_pose``. Frames have no timestamps: frame k gets k/30 s.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Iterator

import numpy as np

from navaid import Frame, Intrinsics, SensorError

from ._images import read_color, read_depth

__all__ = ["detect", "open_source", "ImageFolderSource", "find_pairs"]

DEFAULT_DEPTH_SCALE = 1.0 / 1000.0
FRAME_PERIOD = 1.0 / 30.0
_IMAGE = (".png", ".jpg", ".jpeg")


def _natural(key: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", key)]


def find_pairs(path: Path) -> list[tuple[str, Path, Path]]:
    """(key, colour file, depth file) of every pair in ``path``, in natural name order."""
    colors: dict[str, Path] = {}
    depths: dict[str, Path] = {}
    if (path / "color").is_dir() and (path / "depth").is_dir():
        colors = {p.stem: p for p in (path / "color").iterdir() if p.suffix.lower() in _IMAGE}
        depths = {p.stem: p for p in (path / "depth").iterdir() if p.suffix.lower() == ".png"}
    else:
        for p in path.iterdir():
            name = p.name
            if p.suffix.lower() not in _IMAGE or "mask" in name:
                continue
            m = re.match(r"^(.*)\.(color|depth)\.\w+$", name)
            if m:
                (colors if m.group(2) == "color" else depths)[m.group(1)] = p
                continue
            m = re.match(r"^([cd])_(.+)\.\w+$", name)
            if m:
                (colors if m.group(1) == "c" else depths)[m.group(2)] = p
    keys = sorted(set(colors) & set(depths), key=_natural)
    return [(k, colors[k], depths[k]) for k in keys]


def detect(path: Path) -> bool:
    return path.is_dir() and bool(find_pairs(path))


def _read_pose(path: Path) -> np.ndarray | None:
    try:
        values = [float(v) for v in path.read_text().replace(",", " ").split()]
    except (OSError, ValueError):
        return None
    return np.asarray(values).reshape(4, 4) if len(values) == 16 else None


class ImageFolderSource:
    """Frames of an image-pair folder."""

    def __init__(self, path: Path, config):
        if config.intrinsics is None:
            raise SensorError(
                f"{path}: an image folder has no calibration; give `intrinsics: {{width, height, "
                "fx, fy, cx, cy}}` (px) and `depth_scale:` (m per unit) in the sensor config"
            )
        c = config.intrinsics
        self.intrinsics = Intrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
        self.depth_scale = config.depth_scale or DEFAULT_DEPTH_SCALE
        self.path = path
        self.pairs = find_pairs(path)
        self.expected_frames = len(self.pairs)
        self.corrupt_frames = 0
        self.lost = ""
        self.poses = {k: path / f"{k}.pose.txt" for k, _, _ in self.pairs if (path / f"{k}.pose.txt").is_file()}
        self.provides = ("color", "depth", "ground_truth_pose") if self.poses else ("color", "depth")

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        for key, color_path, depth_path in self.pairs:
            color = read_color(color_path)
            depth = read_depth(depth_path, self.depth_scale)
            if color is None or depth is None or color.shape[:2] != depth.shape:
                self.corrupt_frames += 1
                continue
            h, w = depth.shape
            if (w, h) != (self.intrinsics.width, self.intrinsics.height):
                raise SensorError(
                    f"{depth_path}: image is {w}×{h} but the intrinsics are for "
                    f"{self.intrinsics.width}×{self.intrinsics.height}"
                )
            yield Frame(
                index=index,
                timestamp=index * FRAME_PERIOD,
                receive_time=time.time(),
                intrinsics=self.intrinsics,
                color=color,
                depth=depth,
                ground_truth_pose=_read_pose(self.poses[key]) if key in self.poses else None,
            )
            index += 1

    def close(self) -> None:
        pass


def open_source(path: Path, config) -> ImageFolderSource:
    return ImageFolderSource(path, config)
