"""The ``sr4000`` sensor's ctypes binding, run for real against a C stand-in for libMesaSR
(tests/sensors/mesasr_standin.c, built with gcc): fixed frames of a fronto-parallel wall at
Z = 2.0 + 0.25·(k mod 4) m through a 220 px pinhole centred at (87.5, 71.5), MESA axes."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from pydantic import ValidationError

from navaid import RunContext, SensorError
from navaid.testing import run_profile
from navaid_plugins.sr4000 import ACQUIRE_MODE, SR4000Config, SR4000Sensor
from navaid_plugins.sr4000.mesasr import AM_CONF_MAP, MODULATION_MHZ, integration_code

F, CX, CY = 220.0, 87.5, 71.5


def open_sensor(library, **config) -> SR4000Sensor:
    sensor = SR4000Sensor(SR4000Config(library=str(library), **config), RunContext())
    sensor.open()
    return sensor


def expected_points(z: float) -> np.ndarray:
    v, u = np.mgrid[0:144, 0:176].astype(np.float64)
    pts = np.stack([(u - CX) / F * z, (v - CY) / F * z, np.full_like(u, z)], axis=-1)
    pts[:, 0] = 0.0  # column 0 is unmeasured in the stand-in
    return pts


def test_frames_carry_points_depth_amplitude_confidence_in_opencv_axes(mesasr_standin):
    sensor = open_sensor(mesasr_standin)
    try:
        for k in range(5):
            frame = sensor.read()
            z = 2.0 + 0.25 * (k % 4)
            assert frame.index == k
            assert frame.depth.shape == (144, 176) and frame.depth.dtype == np.float32
            assert frame.points.shape == (144, 176, 3) and frame.points.dtype == np.float32
            np.testing.assert_allclose(frame.points, expected_points(z), atol=1e-5)
            np.testing.assert_array_equal(frame.depth, frame.points[..., 2])
            assert (frame.depth[:, 0] == 0).all() and (frame.depth[:, 1:] == np.float32(z)).all()
            # x grows to the right (with the column), y downwards (with the row): OpenCV axes
            assert frame.points[72, 170, 0] > 0 > frame.points[72, 5, 0]
            assert frame.points[140, 88, 1] > 0 > frame.points[3, 88, 1]
            v, u = np.mgrid[0:144, 0:176]
            np.testing.assert_array_equal(frame.amplitude, 1000 + 10 * v + u)
            assert frame.confidence[15, 25] == pytest.approx(1000 / 65535)
            assert frame.confidence[100, 100] == 1.0
            assert frame.confidence.min() >= 0 and frame.confidence.max() <= 1
        assert frame.timestamp > 1e9  # host clock (s, Unix)
        intr = frame.intrinsics
        assert (intr.width, intr.height) == (176, 144)
        assert intr.fx == pytest.approx(F, rel=1e-6) and intr.fy == pytest.approx(F, rel=1e-6)
        assert intr.cx == pytest.approx(CX, abs=1e-4) and intr.cy == pytest.approx(CY, abs=1e-4)
    finally:
        sensor.close()


def test_confidence_threshold_invalidates_low_confidence_pixels(mesasr_standin):
    sensor = open_sensor(mesasr_standin, min_confidence=0.5)
    try:
        frame = sensor.read()
    finally:
        sensor.close()
    block = (slice(10, 20), slice(20, 30))
    assert (frame.depth[block] == 0).all() and (frame.points[block] == 0).all()
    assert int((frame.depth == 0).sum()) == 144 + 100  # column 0 and the low-confidence block
    assert frame.confidence[block].max() == pytest.approx(1000 / 65535)  # confidence itself kept


def test_settings_reach_the_library(mesasr_standin):
    sensor = open_sensor(mesasr_standin, modulation_mhz=15.0, integration_ms=6.1)
    try:
        camera = sensor._camera
        lib, cam = camera.lib, camera.cam
        lib.SR_GetModulationFrequency.argtypes = lib.SR_GetIntegrationTime.argtypes = lib.SR_GetMode.argtypes = [ctypes.c_void_p]
        lib.SR_GetIntegrationTime.restype = ctypes.c_ubyte
        assert lib.SR_GetModulationFrequency(cam) == MODULATION_MHZ[15.0] == 6
        assert lib.SR_GetIntegrationTime(cam) == integration_code(6.1) == 58
        assert lib.SR_GetMode(cam) == ACQUIRE_MODE and ACQUIRE_MODE & AM_CONF_MAP
    finally:
        sensor.close()


def test_ethernet_connection(mesasr_standin):
    sensor = open_sensor(mesasr_standin, connection="eth", address="192.168.1.42")
    try:
        assert sensor.read().depth[72, 88] == np.float32(2.0)
        assert sensor.stats()["connection"] == "eth 192.168.1.42"
    finally:
        sensor.close()
    with pytest.raises(SensorError, match="no SR4000 answers at 10.0.0.9"):
        open_sensor(mesasr_standin, connection="eth", address="10.0.0.9")


def test_no_usb_camera(mesasr_standin, monkeypatch):
    monkeypatch.setenv("MESASR_STANDIN_NO_USB", "1")
    with pytest.raises(SensorError, match="no SR4000 found on USB"):
        open_sensor(mesasr_standin)


def test_missing_library_names_it(tmp_path):
    with pytest.raises(SensorError, match=r"libmesasr .*not installed or not found.*nope/libmesasr\.so"):
        open_sensor(tmp_path / "nope" / "libmesasr.so")
    sensor = SR4000Sensor(SR4000Config(), RunContext())  # the default names: not installed here
    with pytest.raises(SensorError, match="libmesasr"):
        sensor.open()


def test_config_is_validated():
    with pytest.raises(ValidationError, match="supports 14.5, 15, 15.5, 29, 30, 31 MHz"):
        SR4000Config(modulation_mhz=20)
    with pytest.raises(ValidationError, match="needs `address:`"):
        SR4000Config(connection="eth")
    with pytest.raises(ValidationError):
        SR4000Config(integration_ms=30.0)


def test_navaid_run_ends_cleanly_when_the_camera_is_unplugged(mesasr_standin, monkeypatch, tmp_path):
    monkeypatch.setenv("MESASR_STANDIN_FAIL_AFTER", "3")
    profile = {"name": "sr4000-standin", "sensor": {"plugin": "sr4000", "library": str(mesasr_standin)}}
    result = run_profile(profile, out_dir=tmp_path / "run", max_frames=10)
    assert result.exit_code == 1
    assert result.frames == 3
    assert "SR_Acquire" in result.report["sensor_error"] and "usb" in result.report["sensor_error"]
    assert (tmp_path / "run" / "report.json").is_file()


def test_navaid_run_realtime(mesasr_standin, tmp_path):
    profile = {"name": "sr4000-standin", "sensor": {"plugin": "sr4000", "library": str(mesasr_standin)}}
    result = run_profile(profile, out_dir=tmp_path / "run", max_frames=20, mode="realtime")
    # the stand-in delivers frames as fast as it is asked: keep-last-1 may drop some
    assert result.exit_code == 0 and result.frames + result.report["dropped"] == 20 and result.frames > 0
    assert result.report["sensor_error"] is None and not result.report["errors"]
    assert result.report["sensor"]["intrinsics"]["fx"] == pytest.approx(F)
