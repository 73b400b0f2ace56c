"""The ``recording`` sensor's SR4000 formats: the MESA ASCII export and the binary ``.bdat`` dumps.

The real VCU frames are read in place from ../shared/data (internal testing only, never copied);
the always-run tests write their own small SR4000-format files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navaid import RunContext
from navaid.testing import run_profile
from navaid_plugins.recording import RecordingConfig, RecordingSensor, detect_format
from navaid_plugins.recording import sr4000 as fmt

H, W = 144, 176


def read_all(path: Path) -> tuple[list, RecordingSensor]:
    sensor = RecordingSensor(RecordingConfig(path=str(path)), RunContext())
    frames = []
    while (frame := sensor.read()) is not None:
        frames.append(frame)
    sensor.close()
    return frames, sensor


# -- writers of SR4000-format fixtures ---------------------------------------------------------
def mesa_scene(z0: float, f: float = 224.0, cx: float = 87.5, cy: float = 71.5):
    """MESA-axes planes (X left, Y up, Z forward) of a tilted plane: Z grows towards the top rows."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    z = z0 + 0.01 * (H - 1 - v)
    x = -(u - cx) / f * z
    y = -(v - cy) / f * z
    return x, y, z


def write_ascii(path: Path, x, y, z, amplitude, confidence, t_ms: float) -> None:
    def block(a, fmt_="%.4f"):
        return "\n".join("\t".join(fmt_ % v for v in row) for row in a)

    path.write_text(
        "% Calibrated Distance\n" + block(z) + "\n"
        "% Calibrated xVector\n" + block(x) + "\n"
        "% Calibrated yVector\n" + block(y) + "\n"
        "% Amplitude\n" + block(amplitude, "%d") + "\n"
        "% Confidence map\n" + block(confidence, "%d") + "\n"
        "% additional data / time stamp [ms]\n" + "\t".join([f"{t_ms:g}"] + ["nan"] * (W - 1)) + "\n"
    )


def write_bdat(path: Path, x, y, z, amplitude, confidence) -> None:
    planes = np.stack([z, x, y]).astype("<f4")
    maps = np.stack([amplitude, confidence]).astype("<u2")
    path.write_bytes(planes.tobytes() + maps.tobytes())


# -- always-run tests on generated fixtures ------------------------------------------------------
def test_ascii_export_folder(tmp_path):
    folder = tmp_path / "export"
    folder.mkdir()
    v, u = np.mgrid[0:H, 0:W]
    amplitude = 500 + u + v
    confidence = np.full((H, W), 7)
    confidence[:5, :] = 0  # "no confidence": unmeasured
    for k, t in enumerate([0, 32, 63]):
        x, y, z = mesa_scene(1.0 + 0.1 * k)
        z[0, 0] = 0.0023  # the export's value for an unmeasured pixel
        write_ascii(folder / f"frm_{k + 1:04d}.dat", x, y, z, amplitude, confidence - (u % 2) * (k == 2), t)
    (folder / "frm_0010.dat").write_text("% Calibrated Distance\n1 2 3\n")  # truncated: corrupt
    assert detect_format(folder) == "sr4000"
    frames, sensor = read_all(folder)
    assert [f.timestamp for f in frames] == [0.0, 0.032, 0.063]
    assert [f.index for f in frames] == [0, 1, 2]
    for k, frame in enumerate(frames):
        x, y, z = mesa_scene(1.0 + 0.1 * k)
        ok = np.ones((H, W), bool)
        ok[:5, :] = False
        np.testing.assert_allclose(frame.points[..., 0][ok], -x[ok], atol=6e-5)  # 4 decimals in the file
        np.testing.assert_allclose(frame.points[..., 1][ok], -y[ok], atol=6e-5)
        np.testing.assert_allclose(frame.depth[ok], z[ok], atol=6e-5)
        assert (frame.depth[:5] == 0).all() and (frame.points[:5] == 0).all()
        np.testing.assert_array_equal(frame.amplitude, amplitude)
    assert frames[0].confidence[100, 100] == 1.0 and frames[2].confidence[100, 101] == pytest.approx(6 / 7)
    assert frames[0].intrinsics.fx == pytest.approx(224.0, rel=1e-3)
    assert frames[0].intrinsics.cy == pytest.approx(71.5, abs=0.05)
    stats = sensor.stats()
    assert stats["corrupt_frames"] == 1 and "frm_0010.dat" in stats["lost"]


def test_bdat_dumps(tmp_path):
    folder = tmp_path / "dumps"
    folder.mkdir()
    v, u = np.mgrid[0:H, 0:W]
    written = {}
    for n in (724, 726, 730):
        x, y, z = mesa_scene(1.5 + n / 1000)
        amp, conf = (100 * u + v).astype(np.uint16), np.full((H, W), 60000, np.uint16)
        write_bdat(folder / f"d1_{n:04d}.bdat", x, y, z, amp, conf)
        written[n] = (x.astype("<f4"), y.astype("<f4"), z.astype("<f4"), amp)
    (folder / "d1_0731.bdat").write_bytes(b"\0" * 1000)  # wrong size: corrupt
    frames, sensor = read_all(folder)
    assert [f.timestamp for f in frames] == pytest.approx([724 / 30, 726 / 30, 730 / 30])
    for frame, (x, y, z, amp) in zip(frames, written.values()):
        np.testing.assert_array_equal(frame.points[..., 0], -x)  # bit-exact float32 planes
        np.testing.assert_array_equal(frame.points[..., 1], -y)
        np.testing.assert_array_equal(frame.depth, z)
        np.testing.assert_array_equal(frame.amplitude, amp)
        assert frame.confidence.max() == pytest.approx(60000 / 65535)
    assert sensor.stats()["corrupt_frames"] == 1
    single, _ = read_all(folder / "d1_0726.bdat")
    assert len(single) == 1 and single[0].timestamp == pytest.approx(726 / 30)


def test_detection_leaves_other_folders_alone(tmp_path):
    (tmp_path / "notes.dat").write_text("1 2 3\n")
    assert not fmt.detect(tmp_path)
    assert not fmt.detect(tmp_path / "missing")
    tum = tmp_path / "tum"
    tum.mkdir()
    (tum / "rgb.txt").write_text("")
    (tum / "depth.txt").write_text("")
    assert not fmt.detect(tum)


def test_navaid_run_on_an_export(tmp_path):
    folder = tmp_path / "export"
    folder.mkdir()
    for k in range(4):
        x, y, z = mesa_scene(2.0)
        write_ascii(folder / f"frm_{k:04d}.dat", x, y, z, np.full((H, W), 900), np.full((H, W), 7), 33 * k)
    result = run_profile({"name": "sr4000-file", "sensor": {"plugin": "recording", "path": str(folder)}}, out_dir=tmp_path / "run")
    assert result.exit_code == 0 and result.frames == 4
    assert result.report["sensor"]["format"] == "sr4000"


# -- the real VCU frames (../shared/data) -------------------------------------------------------
def check_real_frame(frame) -> None:
    """Valid XYZ, amplitude and confidence, and axes as OpenCV's on the pixel grid."""
    assert frame.points.shape == (H, W, 3) and frame.depth.shape == (H, W)
    assert np.isfinite(frame.points).all()
    ok = frame.depth > 0
    assert ok.mean() > 0.8  # the rest: zero confidence (phase-wrapped returns beyond 5 m) or Z < 0.1 m
    assert 0.9 < float(np.median(frame.depth[ok])) < 4.5 and float(frame.depth.max()) < 5.5
    np.testing.assert_array_equal(frame.depth, frame.points[..., 2])
    assert frame.amplitude.shape == (H, W) and frame.amplitude.max() > 100
    assert frame.confidence.min() >= 0 and frame.confidence.max() <= 1 and frame.confidence.mean() > 0.3
    v, u = np.nonzero(ok)
    p = frame.points[ok]
    assert np.corrcoef(p[:, 0] / p[:, 2], u)[0, 1] > 0.99  # x right
    assert np.corrcoef(p[:, 1] / p[:, 2], v)[0, 1] > 0.99  # y down
    # the floor, in the bottom rows, lies below the camera: y > 0 in OpenCV axes
    bottom = frame.points[-10:][ok[-10:]]
    assert np.median(bottom[:, 1]) > 0.2
    assert 200 < frame.intrinsics.fx < 250 and 200 < frame.intrinsics.fy < 250


@pytest.mark.shared_data
@pytest.mark.parametrize("group", ["Y1", "Y2", "Y3", "Y4"])
def test_vcu_ascii_frames(sr4000_samples, group):
    frames, sensor = read_all(sr4000_samples / "slam_matlab_VRO_Translation" / group)
    assert len(frames) == 4 and sensor.stats()["corrupt_frames"] == 0
    stamps = [f.timestamp for f in frames]
    assert stamps[0] == 0.0 and all(b > a for a, b in zip(stamps, stamps[1:])) and stamps[-1] < 0.1
    for frame in frames:
        check_real_frame(frame)
        assert set(np.unique(frame.confidence * 7).round(3)) <= {float(c) for c in range(8)}


@pytest.mark.shared_data
def test_vcu_bdat_frames(sr4000_samples):
    frames, sensor = read_all(sr4000_samples / "visual_odometry_bdat")
    assert len(frames) == 2 and sensor.stats()["corrupt_frames"] == 0
    assert [f.timestamp for f in frames] == pytest.approx([724 / 30, 726 / 30])
    for frame in frames:
        check_real_frame(frame)
        assert 1.0 <= float(frame.depth[frame.depth > 0].min()) and float(frame.depth.max()) < 4.2
