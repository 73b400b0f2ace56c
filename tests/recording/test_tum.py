"""TUM RGB-D folders: one-to-one colour/depth pairing within 20 ms, ground truth and
accelerometer carried along, intrinsics from the fr1/fr2/fr3 name or the config."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import SensorError
from navaid.tum import read_trajectory
from navaid_plugins.recording import RecordingSensor
from navaid_plugins.recording.tum import TUM_INTRINSICS
from tests.conftest import shared_data

from .synthetic import TUM_SCALE, color_image, depth_units, regular_tum_folder, write_tum_folder


def read_all(path, **config) -> tuple[RecordingSensor, list]:
    sensor = RecordingSensor(RecordingSensor.Config(path=str(path), **config))
    sensor.open()
    frames = []
    while (frame := sensor.read()) is not None:
        frames.append(frame)
    sensor.close()
    return sensor, frames


def color_key(frame) -> int:
    return int(frame.color[0, 0, 0])


def depth_key(frame) -> int:
    units = np.rint(frame.depth[5, 5] / TUM_SCALE)
    return int((units - 5000 - (5 * 32 + 5) % 97) // 100)


def test_pairing_is_one_to_one_within_20ms_not_nearest_with_repeats(tmp_path):
    # rgb 1 is nearest to depth 0 (15 ms) and rgb 2 to depth 1 (16 ms); rgb 0 is also within
    # 20 ms of depth 0 (18 ms) but depth 0 is taken; rgb 3 has no depth within 20 ms.
    rgb_t = [10.000, 10.033, 10.066, 10.200]
    depth_t = [10.018, 10.050]
    folder = write_tum_folder(tmp_path / "rgbd_dataset_freiburg1_x", rgb_t, depth_t)
    sensor, frames = read_all(folder)
    assert [(color_key(f), depth_key(f)) for f in frames] == [(1, 0), (2, 1)]
    assert [f.timestamp for f in frames] == [10.033, 10.066]  # a frame's time is its colour time
    assert [f.index for f in frames] == [0, 1]
    assert sensor.expected_frames() == 2
    # what nearest-timestamp pairing with repeats would have given instead: 4 frames
    nearest = [int(np.argmin(np.abs(np.array(depth_t) - t))) for t in rgb_t]
    assert nearest == [0, 0, 1, 1] and len(frames) < len(nearest)


def test_pairing_threshold_is_strictly_below_20ms(tmp_path):
    folder = write_tum_folder(tmp_path / "fr1_edge", [5.0, 6.0], [5.0199, 6.0201])
    _, frames = read_all(folder)
    assert [f.timestamp for f in frames] == [5.0]


def test_images_decode_exactly_with_the_tum_depth_factor(tmp_path):
    folder = regular_tum_folder(tmp_path / "fr1_synthetic", frames=3)
    _, frames = read_all(folder)
    for k, frame in enumerate(frames):
        np.testing.assert_array_equal(frame.color, color_image(k))
        assert frame.depth.dtype == np.float32
        np.testing.assert_array_equal(frame.depth, depth_units(k).astype(np.float32) * TUM_SCALE)
        assert frame.depth[0, 0] == 0.0  # invalid stays 0
        assert frame.intrinsics == TUM_INTRINSICS["fr1"]


def test_ground_truth_and_accelerometer_are_carried_along(tmp_path):
    folder = regular_tum_folder(tmp_path / "fr1_synthetic", frames=4)
    sensor, frames = read_all(folder)
    assert {"ground_truth_pose", "imu"} <= set(sensor.provides)
    for k, frame in enumerate(frames):
        # ground truth at 100 Hz: the sample nearest the colour time, x = 0.01 × sample number
        sample = round((frame.timestamp - 1000.0) * 100)
        assert frame.ground_truth_pose[0, 3] == pytest.approx(0.01 * sample, abs=1e-9)
        np.testing.assert_allclose(frame.ground_truth_pose[:3, :3], np.eye(3))
        # accelerometer samples between the previous frame and this one, in order
        times = [s.timestamp for s in frame.imu]
        assert times == sorted(times) and all(t <= frame.timestamp for t in times)
        if k > 0:
            assert all(t > frames[k - 1].timestamp for t in times)
            assert 15 <= len(times) <= 18  # 500 Hz over 1/30 s
        # the file says a_y = -9.8 (Kinect axes); the camera frame has y = -a_y
        assert all(s.accel[1] == pytest.approx(9.8) and s.gyro is None for s in frame.imu)
    first = frames[0].imu
    assert first[0].timestamp == pytest.approx(1000.0 - 10 / 500)  # everything before frame 0


def test_frame_without_ground_truth_within_20ms_gets_none(tmp_path):
    folder = write_tum_folder(
        tmp_path / "fr1_gap", [1.0, 2.0], [1.005, 2.005], groundtruth=[(1.01, [0, 0, 0, 0, 0, 0, 1]), (2.5, [1, 1, 1, 0, 0, 0, 1])]
    )
    _, frames = read_all(folder)
    assert frames[0].ground_truth_pose is not None and frames[1].ground_truth_pose is None


def test_intrinsics_from_the_config_when_the_name_does_not_say(tmp_path):
    folder = write_tum_folder(tmp_path / "my_kinect", [1.0], [1.001])
    with pytest.raises(SensorError, match="fr1, fr2 or fr3"):
        read_all(folder)
    intr = {"width": 32, "height": 24, "fx": 30.0, "fy": 30.0, "cx": 15.5, "cy": 11.5}
    _, frames = read_all(folder, intrinsics=intr)
    assert (frames[0].intrinsics.fx, frames[0].intrinsics.width) == (30.0, 32)


def test_start_and_step(tmp_path):
    folder = regular_tum_folder(tmp_path / "fr1_synthetic", frames=6)
    sensor, frames = read_all(folder, start=1, step=2)
    assert [color_key(f) for f in frames] == [1, 3, 5]
    assert sensor.expected_frames() == 3


def test_malformed_lines_name_the_file_and_line(tmp_path):
    folder = regular_tum_folder(tmp_path / "fr1_synthetic", frames=2)
    (folder / "accelerometer.txt").write_text("# acc\n1000.0 0 9.8 0\n1000.1 zero 1 1\n")
    with pytest.raises(SensorError, match=r"accelerometer.txt:3"):
        read_all(folder)


def test_real_fr1_rpy_pairs_every_frame_within_20ms():
    folder = shared_data("tum_fr1_rpy")
    sensor, frames = read_all(folder, step=10)
    assert sensor.expected_frames() == 15 and len(frames) == 15
    rgb = dict(line.split() for line in (folder / "rgb.txt").read_text().splitlines() if not line.startswith("#"))
    assert all(f"{f.timestamp:.6f}" in rgb for f in frames)
    gt_t, gt = read_trajectory(folder / "groundtruth.txt")
    for frame in frames:
        k = int(np.argmin(np.abs(gt_t - frame.timestamp)))
        np.testing.assert_allclose(frame.ground_truth_pose, gt[k], atol=1e-9)
        assert frame.imu and 0.5 < np.linalg.norm(frame.imu[-1].accel) / 9.81 < 1.5
        valid = frame.depth[frame.depth > 0]
        assert 0.5 < float(np.median(valid)) < 10.0
