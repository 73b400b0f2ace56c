"""Folders of colour/depth image pairs: the real single frames in ../shared/data (intrinsics as
their SOURCE.md states them) and the color/ + depth/ layout."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from navaid import SensorError
from navaid_plugins.recording import RecordingSensor, detect_format
from tests.conftest import shared_data

from .synthetic import color_image, depth_units

#: Structure Sensor (SOURCE.md, color_structure_sensor_intri.txt): fx = fy = 531.78, cx 319.5, cy 239.5.
STRUCTURE = {"width": 640, "height": 480, "fx": 531.779968, "fy": 531.780029, "cx": 319.5, "cy": 239.5}
#: RealSense D435 colour at 640×480 (SOURCE.md: fx ≈ fy ≈ 615, cx ≈ 320, cy ≈ 240, unverified).
D435 = {"width": 640, "height": 480, "fx": 615.0, "fy": 615.0, "cx": 320.0, "cy": 240.0}


def read_all(path, **config):
    sensor = RecordingSensor(RecordingSensor.Config(path=str(path), **config))
    sensor.open()
    frames = []
    while (frame := sensor.read()) is not None:
        frames.append(frame)
    sensor.close()
    return sensor, frames


def test_structure_sensor_frames_in_millimetres():
    folder = shared_data("structure_sensor_floor_foot_vcu")
    assert detect_format(folder) == "images"
    sensor, frames = read_all(folder, intrinsics=STRUCTURE, depth_scale=0.001)
    assert len(frames) == 2 and sensor.stats()["corrupt_frames"] == 0  # c_216/d_216 and c_784/d_784
    raw = cv2.imread(str(folder / "d_216.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(frames[0].depth, raw.astype(np.float32) * np.float32(0.001))
    bgr = cv2.imread(str(folder / "c_216.png"))
    np.testing.assert_array_equal(frames[0].color, bgr[..., ::-1])
    valid = frames[0].depth[frames[0].depth > 0]
    assert 0.3 < float(np.median(valid)) < 1.5  # SOURCE.md: floor 0.4–1.2 m away
    assert frames[0].intrinsics.fx == pytest.approx(531.78, abs=1e-3)
    assert frames[0].ground_truth_pose is None and frames[1].timestamp > frames[0].timestamp


def test_vreloc_frame_with_its_vicon_pose():
    folder = shared_data("vreloc_d435_single_frame")
    sensor, frames = read_all(folder, intrinsics=D435, depth_scale=0.001)
    assert len(frames) == 1 and "ground_truth_pose" in sensor.provides
    (frame,) = frames
    valid = frame.depth[frame.depth > 0]
    assert float(np.median(valid)) == pytest.approx(2.48, abs=0.1)  # SOURCE.md: p50 2.48 m
    pose = np.loadtxt(folder / "frame-000000.pose.txt", delimiter=",")
    np.testing.assert_array_equal(frame.ground_truth_pose, pose)
    assert frame.color.shape == (480, 640, 3) and frame.color.dtype == np.uint8


def test_image_folder_needs_intrinsics():
    folder = shared_data("vreloc_d435_single_frame")
    with pytest.raises(SensorError, match="intrinsics"):
        read_all(folder)


def test_wrong_intrinsics_size_is_a_sensor_error():
    folder = shared_data("structure_sensor_floor_foot_vcu")
    with pytest.raises(SensorError, match="640×480"):
        read_all(folder, intrinsics={**STRUCTURE, "width": 320, "height": 240})


def test_color_and_depth_subfolders_pair_by_name(tmp_path):
    (tmp_path / "color").mkdir()
    (tmp_path / "depth").mkdir()
    for k in (2, 10, 1):
        cv2.imwrite(str(tmp_path / "color" / f"{k:05d}.png"), cv2.cvtColor(color_image(k), cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(tmp_path / "depth" / f"{k:05d}.png"), depth_units(k))
    cv2.imwrite(str(tmp_path / "depth" / "00099.png"), depth_units(99))  # no colour: not a pair
    intr = {"width": 32, "height": 24, "fx": 30.0, "fy": 30.0, "cx": 15.5, "cy": 11.5}
    sensor, frames = read_all(tmp_path, intrinsics=intr, depth_scale=1 / 5000)
    assert sensor.expected_frames() == 3
    assert [int(f.color[0, 0, 0]) for f in frames] == [1, 2, 10]  # natural order
    np.testing.assert_array_equal(frames[2].depth, depth_units(10).astype(np.float32) * np.float32(1 / 5000))
    assert [f.timestamp for f in frames] == pytest.approx([0, 1 / 30, 2 / 30])


def test_an_undecodable_pair_is_skipped_and_counted(tmp_path):
    for k in (1, 2, 3):
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.color.png"), cv2.cvtColor(color_image(k), cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(tmp_path / f"frame-{k:06d}.depth.png"), depth_units(k))
    data = (tmp_path / "frame-000002.depth.png").read_bytes()
    (tmp_path / "frame-000002.depth.png").write_bytes(data[: len(data) // 3])
    intr = {"width": 32, "height": 24, "fx": 30.0, "fy": 30.0, "cx": 15.5, "cy": 11.5}
    sensor, frames = read_all(tmp_path, intrinsics=intr)
    assert [int(f.color[0, 0, 0]) for f in frames] == [1, 3]
    assert sensor.stats()["corrupt_frames"] == 1
