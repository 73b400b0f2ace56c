"""TUM RGB-D folders (Sturm et al., IROS 2012): ``rgb.txt`` and ``depth.txt`` list
``timestamp filename`` lines; ``groundtruth.txt`` (``timestamp tx ty tz qx qy qz qw``, T_world_camera)
and ``accelerometer.txt`` (``timestamp ax ay az``, m/s², the Kinect's own axes) are optional.
Accelerometer samples are turned into the camera frame (OpenCV axes) as (−a_x, −a_y, a_z): the
mapping fitted against fr1/rpy's ground truth (gravity direction within 3°).

Colour and depth are paired one-to-one within 20 ms, greedily by smallest time difference, as the
TUM tools' ``associate.py`` does (the Kinect's colour and depth are not simultaneous). A frame's
timestamp is its colour timestamp. Ground truth is the sample nearest the colour timestamp when one
lies within 20 ms. Depth PNGs hold 1/5000 m units. Intrinsics come from the fr1/fr2/fr3 name of the
folder (TUM's published calibration of each Kinect), else from the config.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator

import numpy as np

from navaid import Frame, ImuSample, Intrinsics, SensorError
from navaid.metrics.trajectory import associate
from navaid.tum import tum_to_pose

from ._images import read_color, read_depth

__all__ = ["detect", "open_source", "TumSource", "TUM_INTRINSICS", "read_list", "read_table"]

#: TUM's calibrations (https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats), 640×480.
TUM_INTRINSICS: dict[str, Intrinsics] = {
    "fr1": Intrinsics(640, 480, 517.3, 516.5, 318.6, 255.3, (0.2624, -0.9531, -0.0054, 0.0026, 1.1633)),
    "fr2": Intrinsics(640, 480, 520.9, 521.0, 325.1, 249.7, (0.2312, -0.7849, -0.0033, -0.0001, 0.9172)),
    "fr3": Intrinsics(640, 480, 535.4, 539.2, 320.1, 247.6),
}
DEPTH_SCALE = 1.0 / 5000.0
#: Kinect accelerometer axes → camera axes (x right, y down, z forward), per component.
KINECT_ACCEL_TO_CAMERA = (-1.0, -1.0, 1.0)
MAX_DIFFERENCE = 0.02


def detect(path: Path) -> bool:
    return path.is_dir() and (path / "rgb.txt").is_file() and (path / "depth.txt").is_file()


def read_list(path: Path, columns: int) -> tuple[np.ndarray, list[list[str]]]:
    """(timestamps, remaining columns) of a TUM text file; malformed lines raise SensorError."""
    stamps, rows = [], []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            t = float(parts[0])
        except ValueError:
            raise SensorError(f"{path}:{n}: expected a timestamp first, got {line!r}") from None
        if len(parts) < columns:
            raise SensorError(f"{path}:{n}: expected {columns} columns, got {len(parts)}")
        stamps.append(t)
        rows.append(parts[1:columns])
    return np.asarray(stamps, dtype=np.float64), rows


def read_table(path: Path, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (N,), values (N, columns − 1) float64) of a numeric TUM text file, sorted by
    time; a line with a non-number raises SensorError naming it."""
    stamps, rows = [], []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) < columns:
            raise SensorError(f"{path}:{n}: expected {columns} columns, got {len(parts)}")
        try:
            values = [float(p) for p in parts[:columns]]
        except ValueError:
            raise SensorError(f"{path}:{n}: expected {columns} numbers, got {line!r}") from None
        stamps.append(values[0])
        rows.append(values[1:])
    order = np.argsort(stamps, kind="stable")
    return np.asarray(stamps, dtype=np.float64)[order], np.asarray(rows, dtype=np.float64).reshape(-1, columns - 1)[order]


def _finite(stamps: np.ndarray, rows: list) -> tuple[np.ndarray, list]:
    """The lines whose timestamp is a finite number (nan/inf lines can pair with nothing)."""
    keep = np.isfinite(stamps)
    return stamps[keep], [row for row, k in zip(rows, keep) if k]


def _intrinsics(path: Path, config) -> Intrinsics:
    if config.intrinsics is not None:
        c = config.intrinsics
        return Intrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
    name = path.resolve().name.lower().replace("freiburg", "fr")
    for key, intr in TUM_INTRINSICS.items():
        if key in name:
            return intr
    raise SensorError(
        f"{path}: cannot tell the TUM camera (fr1, fr2 or fr3) from the folder name; "
        "give `intrinsics:` in the sensor config"
    )


class TumSource:
    """Frames of one TUM folder, in colour-timestamp order."""

    provides: tuple[str, ...]

    def __init__(self, path: Path, config):
        self.path = path
        self.intrinsics = _intrinsics(path, config)
        self.depth_scale = config.depth_scale or DEPTH_SCALE
        rgb_t, rgb_rows = read_list(path / "rgb.txt", 2)
        depth_t, depth_rows = read_list(path / "depth.txt", 2)
        rgb_t, rgb_rows = _finite(rgb_t, rgb_rows)
        depth_t, depth_rows = _finite(depth_t, depth_rows)
        pairs = associate(rgb_t, depth_t, MAX_DIFFERENCE)
        # in colour-time order even when a list file is not sorted (stable for equal times)
        self.items = sorted(((rgb_t[i], rgb_rows[i][0], depth_rows[j][0]) for i, j in pairs), key=lambda item: item[0])
        self.expected_frames = len(self.items)
        self.corrupt_frames = 0
        self.lost = ""
        self.gt_t = np.empty(0)
        self.gt = np.empty((0, 7))
        provides = ["color", "depth"]
        if (path / "groundtruth.txt").is_file():
            self.gt_t, self.gt = read_table(path / "groundtruth.txt", 8)
            norms = np.linalg.norm(self.gt[:, 3:7], axis=1)
            if not (np.isfinite(self.gt).all() and (norms > 1e-6).all()):
                raise SensorError(f"{path / 'groundtruth.txt'}: a pose with a non-finite value or a zero quaternion")
            provides.append("ground_truth_pose")
        self.acc_t = np.empty(0)
        self.acc = np.empty((0, 3))
        if (path / "accelerometer.txt").is_file():
            self.acc_t, acc = read_table(path / "accelerometer.txt", 4)
            self.acc = acc * KINECT_ACCEL_TO_CAMERA
            provides.append("imu")
        self.provides = tuple(provides)

    def _ground_truth(self, t: float) -> np.ndarray | None:
        if self.gt_t.size == 0:
            return None
        k = int(np.argmin(np.abs(self.gt_t - t)))
        return tum_to_pose(self.gt[k]) if abs(self.gt_t[k] - t) <= MAX_DIFFERENCE else None

    def _imu(self, t_prev: float, t: float) -> list[ImuSample]:
        if self.acc_t.size == 0:
            return []
        lo, hi = np.searchsorted(self.acc_t, [t_prev, t], side="right")
        return [ImuSample(float(self.acc_t[k]), accel=tuple(self.acc[k])) for k in range(lo, hi)]

    def __iter__(self) -> Iterator[Frame]:
        t_prev = -np.inf
        index = 0
        for t, rgb_name, depth_name in self.items:
            color = read_color(self.path / rgb_name)
            depth = read_depth(self.path / depth_name, self.depth_scale)
            if color is None or depth is None or color.shape[:2] != depth.shape:
                self.corrupt_frames += 1
                continue
            yield Frame(
                index=index,
                timestamp=float(t),
                receive_time=time.time(),
                intrinsics=self.intrinsics,
                color=color,
                depth=depth,
                imu=self._imu(t_prev, t),
                ground_truth_pose=self._ground_truth(t),
            )
            index += 1
            t_prev = t

    def close(self) -> None:
        pass


def open_source(path: Path, config) -> TumSource:
    return TumSource(path, config)
