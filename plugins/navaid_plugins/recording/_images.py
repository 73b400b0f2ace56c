"""Image decoding shared by the recording formats (OpenCV)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

__all__ = ["read_color", "read_depth"]


def read_color(path: Path) -> np.ndarray | None:
    """H×W×3 uint8 RGB, or None when the file is missing or not a decodable image."""
    data = np.fromfile(path, dtype=np.uint8) if path.is_file() else None
    if data is None or data.size == 0:
        return None
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_depth(path: Path, scale: float) -> np.ndarray | None:
    """H×W float32 metres (``scale`` metres per unit; 0 stays 0 = invalid), or None when the file
    is missing or not a single-channel 16-bit image."""
    data = np.fromfile(path, dtype=np.uint8) if path.is_file() else None
    if data is None or data.size == 0:
        return None
    raw = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
        return None
    return raw.astype(np.float32) * np.float32(scale)
