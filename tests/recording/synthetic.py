"""Small synthetic recordings for the recording tests: TUM folders written with OpenCV and
in-memory frames with every stream, so each test knows exactly what it should read back."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from navaid import Frame, ImuSample, Intrinsics

TUM_SCALE = np.float32(1.0 / 5000.0)


def color_image(key: int, size: tuple[int, int] = (24, 32)) -> np.ndarray:
    """An RGB image whose pixels encode ``key`` (R = key, G = a gradient, B = 255 − key)."""
    h, w = size
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = key % 256
    img[..., 1] = (np.arange(w)[None, :] * 7 + np.arange(h)[:, None] * 3) % 256
    img[..., 2] = 255 - key % 256
    return img


def depth_units(key: int, size: tuple[int, int] = (24, 32)) -> np.ndarray:
    """16-bit depth units (1/5000 m) whose values encode ``key``, with some invalid (0) pixels."""
    h, w = size
    units = (5000 + 100 * key + np.arange(h * w).reshape(h, w) % 97).astype(np.uint16)
    units[0, :5] = 0
    return units


def write_tum_folder(
    root: Path,
    rgb_times: list[float],
    depth_times: list[float],
    groundtruth: list[tuple[float, list[float]]] | None = None,
    accelerometer: list[tuple[float, float, float, float]] | None = None,
    size: tuple[int, int] = (24, 32),
) -> Path:
    """A TUM RGB-D folder: colour image i encodes key i, depth image j encodes key j."""
    (root / "rgb").mkdir(parents=True, exist_ok=True)
    (root / "depth").mkdir(exist_ok=True)
    rgb_lines = ["# color images", "# timestamp filename"]
    for i, t in enumerate(rgb_times):
        name = f"rgb/{t:.6f}.png"
        assert cv2.imwrite(str(root / name), cv2.cvtColor(color_image(i, size), cv2.COLOR_RGB2BGR))
        rgb_lines.append(f"{t:.6f} {name}")
    depth_lines = ["# depth maps", "# timestamp filename"]
    for j, t in enumerate(depth_times):
        name = f"depth/{t:.6f}.png"
        assert cv2.imwrite(str(root / name), depth_units(j, size))
        depth_lines.append(f"{t:.6f} {name}")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    if groundtruth is not None:
        lines = ["# timestamp tx ty tz qx qy qz qw"]
        lines += [f"{t:.4f} " + " ".join(f"{v:.4f}" for v in values) for t, values in groundtruth]
        (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    if accelerometer is not None:
        lines = ["# timestamp ax ay az"]
        lines += [f"{t:.6f} {ax:.6f} {ay:.6f} {az:.6f}" for t, ax, ay, az in accelerometer]
        (root / "accelerometer.txt").write_text("\n".join(lines) + "\n")
    return root


def regular_tum_folder(root: Path, frames: int = 6, size: tuple[int, int] = (24, 32)) -> Path:
    """A 30 Hz TUM folder (name contains fr1) with depth 12 ms after colour, 100 Hz ground truth
    and 500 Hz accelerometer samples."""
    rgb_t = [1000.0 + k / 30 for k in range(frames)]
    depth_t = [t + 0.012 for t in rgb_t]
    gt = [(1000.0 + k / 100, [0.01 * k, 0.5, 1.5, 0.0, 0.0, 0.0, 1.0]) for k in range(-50, frames * 4 + 50)]
    acc = [(1000.0 + k / 500, 0.1, -9.8, 0.2 + k * 1e-3) for k in range(-10, frames * 17)]
    return write_tum_folder(root, rgb_t, depth_t, gt, acc, size)


INTRINSICS = Intrinsics(32, 24, 30.0, 31.0, 15.5, 11.5, (0.1, -0.01, 0.0, 0.0, 0.0))


def full_frame(index: int, size: tuple[int, int] = (24, 32)) -> Frame:
    """A frame with every stream a sensor may provide (float32 depth exactly 1/5000 m units)."""
    h, w = size
    rng = np.random.default_rng(index)
    T = np.eye(4)
    T[:3, 3] = [0.1 * index, -0.2, 1.0 / 3.0]
    return Frame(
        index=index,
        timestamp=1305031229.528748 + index / 30,
        receive_time=1700000000.123456789 + index / 30,
        intrinsics=INTRINSICS,
        color=color_image(index, size),
        depth=depth_units(index, size).astype(np.float32) * TUM_SCALE,
        amplitude=rng.random((h, w), dtype=np.float32) * 1000,
        confidence=rng.random((h, w), dtype=np.float32),
        points=rng.normal(size=(h, w, 3)).astype(np.float32),
        imu=[ImuSample(1305031229.5 + index / 30 + k / 300, gyro=(0.1, 0.2, 1 / 3), accel=(0.0, -9.81, 0.5)) for k in range(3)],
        ground_truth_pose=T,
        truth={
            "floor_plane_camera": np.array([0.0, -1.0, 0.0, 1.6]),
            "labels": (np.arange(h * w).reshape(h, w) % 5).astype(np.uint8),
            "label_names": {1: "wall", 2: "ground"},
            "obstacles": [{"label": "box", "footprint_abs": np.ones((4, 2)), "height": 0.4, "z_min": 0.0}],
        },
    )
