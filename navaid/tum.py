"""TUM RGB-D trajectory files: ``timestamp tx ty tz qx qy qz qw`` per line (``#`` comments).

Poses are T_world_camera; quaternions are Hamilton, (x, y, z, w) order as the TUM tools write them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

__all__ = [
    "quat_to_matrix",
    "matrix_to_quat",
    "pose_to_tum",
    "tum_to_pose",
    "read_trajectory",
    "write_trajectory",
]


def quat_to_matrix(q: Iterable[float]) -> np.ndarray:
    """3×3 rotation from a unit quaternion (qx, qy, qz, qw); normalised first."""
    x, y, z, w = np.asarray(list(q), dtype=np.float64)
    n = x * x + y * y + z * z + w * w
    if n < 1e-12:
        raise ValueError("zero quaternion")
    s = 2.0 / n
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (qx, qy, qz, qw), qw ≥ 0, of a 3×3 rotation (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def pose_to_tum(T: np.ndarray) -> list[float]:
    """[tx, ty, tz, qx, qy, qz, qw] of a 4×4 pose."""
    T = np.asarray(T, dtype=np.float64)
    return [*T[:3, 3].tolist(), *matrix_to_quat(T[:3, :3]).tolist()]


def tum_to_pose(values: Iterable[float]) -> np.ndarray:
    """4×4 pose from [tx, ty, tz, qx, qy, qz, qw]."""
    v = list(values)
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(v[3:7])
    T[:3, 3] = v[:3]
    return T


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (N,), poses (N, 4, 4)) from a TUM trajectory file.

    Raises ValueError naming the line when a line does not have 8 numbers.
    """
    stamps, poses = [], []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ValueError(f"{path}:{n}: not a number in {line!r}") from None
        if len(values) != 8:
            raise ValueError(f"{path}:{n}: expected 8 values (timestamp tx ty tz qx qy qz qw), got {len(values)}")
        stamps.append(values[0])
        poses.append(tum_to_pose(values[1:]))
    order = np.argsort(stamps, kind="stable")
    return np.asarray(stamps)[order], np.asarray(poses).reshape(-1, 4, 4)[order]


def write_trajectory(path: str | Path, stamps: Iterable[float], poses: Iterable[np.ndarray]) -> None:
    """Write a TUM trajectory file (timestamps with 6 decimals, as the TUM tools do)."""
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for t, T in zip(stamps, poses):
        lines.append(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in pose_to_tum(T)))
    Path(path).write_text("\n".join(lines) + "\n")
