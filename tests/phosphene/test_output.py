"""The ``phosphene`` output: MP4 motion cue (pattern phase), PNG/panel files, the MJPEG page in
headless Chromium, and the plugin contract on a real TUM recording."""

from __future__ import annotations

import shutil
import subprocess
import urllib.request
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from navaid import RunContext
from navaid_plugins.phosphene import PhospheneConfig, PhospheneOutput

from ..conftest import shared_data
from .scenes import corridor_state

TILE = 0.5


def run_output(tmp_path: Path, states, **config) -> PhospheneOutput:
    out = PhospheneOutput(PhospheneConfig(**config), RunContext(out_dir=tmp_path))
    out.open()
    try:
        for s in states:
            out.emit(s)
        report = out.finish()
    finally:
        out.close()
    out.report = report
    return out


def pattern_phase(frame: np.ndarray, renderer, T_abs_camera: np.ndarray, plane_abs: np.ndarray) -> float:
    """The chess pattern's phase along x (m, modulo two tiles) in a decoded phosphene image,
    relative to the camera: the offset δ for which parity(⌊(X − C_x + δ)/tile⌋ + ⌊Y/tile⌋) of the
    floor points (X, Y) seen by the phosphenes under the pose explains the observed white/gray
    phosphenes best. A floor fixed in the absolute frame has δ = C_x (mod 2 tiles): it slides
    past a translating camera and stands still for a static one."""
    gray = frame[..., 0] if frame.ndim == 3 else frame
    cols, rows = np.rint(renderer.display.to_pixels(renderer.map.positions_deg)).astype(int).T
    ok = (rows >= 0) & (rows < gray.shape[0]) & (cols >= 0) & (cols < gray.shape[1])
    value = np.zeros(len(cols))
    value[ok] = gray[rows[ok], cols[ok]]
    white, lit = value > 240, value > 100
    d = renderer.modes.camera.rays_camera @ T_abs_camera[:3, :3].T
    C = T_abs_camera[:3, 3]
    t = -(C @ plane_abs[:3] + plane_abs[3]) / (d @ plane_abs[:3])
    xy = (C + t[:, None] * d)[:, :2]
    use = lit & (t > 0)
    rel_x, y = xy[use, 0] - C[0], xy[use, 1]
    offsets = np.arange(0.0, 2 * TILE, 0.005)
    scores = np.array([np.mean(((np.floor((rel_x + dx) / TILE) + np.floor(y / TILE)) % 2 == 0) == white[use]) for dx in offsets])
    # the best offsets form a plateau (phosphenes sample the floor sparsely): take its circular mean
    best = offsets[scores >= scores.max() - 1e-12]
    angle = np.angle(np.mean(np.exp(2j * np.pi * best / (2 * TILE))))
    return float((angle / (2 * np.pi) * 2 * TILE) % (2 * TILE))


def read_video(path: Path) -> list[np.ndarray]:
    """Every frame of a video (iterated: the ffmpeg reader's length is only an estimate)."""
    with imageio.get_reader(str(path), format="ffmpeg") as reader:
        return [frame for frame in reader]


def circular_error(a: float, b: float, period: float = 2 * TILE) -> float:
    e = (a - b) % period
    return min(e, period - e)


@pytest.mark.parametrize("moving", [True, False])
def test_mp4_chess_floor_moves_only_when_the_camera_translates(tmp_path, moving):
    xs = [0.04 * i if moving else 0.3 for i in range(24)]
    states = [corridor_state(x, index=i, images=False) for i, x in enumerate(xs)]
    out = run_output(tmp_path, states, mode="chess-floor", ceiling_lines=False, sinks=["mp4"])
    frames = read_video(tmp_path / "phosphenes.mp4")
    assert len(frames) == len(states) and frames[0].shape[:2] == (480, 480)
    floor_abs = np.array([0.0, 0.0, 1.0, 0.0])
    phases = [pattern_phase(f, out.renderer, s.world_from_camera, floor_abs) for f, s in zip(frames, states)]
    for x, phase in zip(xs, phases):
        assert circular_error(phase, x) <= 0.03, (x, phase)
    spread = max(circular_error(p, phases[0]) for p in phases)
    if moving:
        assert spread > 0.4  # the pattern has travelled most of a chess period
    else:
        assert spread <= 0.01
        assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).max() <= 2  # same image


def test_png_frames_and_research_panel(tmp_path):
    states = [corridor_state(0.1 * i, index=i) for i in range(3)]
    out = run_output(tmp_path, states, sinks=["png", "panel-png", "panel-mp4"])
    pngs = sorted((tmp_path / "phosphenes").glob("*.png"))
    assert [p.name for p in pngs] == ["000000.png", "000001.png", "000002.png"]
    img = imageio.imread(pngs[0])
    assert img.shape == (480, 480) and img.max() == 255
    panel = imageio.imread(tmp_path / "panel" / "000002.png")
    assert panel.shape[0] == 480 and panel.shape[1] == 2 * 640 + 2 * 480  # RGB | depth | plan | phosphenes
    plan = panel[:, 1280:1760]
    assert (plan[..., 1] > 100).mean() > 0.02  # the green free-space polygon
    assert ((plan[..., 2] > 200) & (plan[..., 0] < 120)).any()  # the blue obstacle footprint
    assert len(read_video(tmp_path / "panel.mp4")) == 3
    assert out.report["files"] == {"png": 3, "panel-png": 3, "panel-mp4": 3}


def test_without_run_folder_only_the_stream_is_possible():
    out = PhospheneOutput(PhospheneConfig(sinks=["mp4", "png"]), RunContext(out_dir=None))
    out.open()
    out.emit(corridor_state(0.0))
    assert out.finish()["frames"] == 1
    out.close()
    out.close()


def test_mjpeg_stream_page_in_headless_chromium(tmp_path):
    out = PhospheneOutput(PhospheneConfig(sinks=["stream"], port=0), RunContext(out_dir=None))
    out.open()
    try:
        for i in range(3):
            out.emit(corridor_state(0.05 * i, index=i))
        url = out.stream_url
        page = urllib.request.urlopen(url, timeout=5).read().decode()
        assert "/stream.mjpg" in page
        jpeg = urllib.request.urlopen(url + "frame.jpg", timeout=5).read()
        assert jpeg[:2] == b"\xff\xd8"
        with urllib.request.urlopen(url + "stream.mjpg", timeout=5) as stream:
            assert stream.headers["Content-Type"].startswith("multipart/x-mixed-replace; boundary=")
            head = stream.read(200)
            assert head.startswith(b"--navaidframe\r\nContent-Type: image/jpeg") and b"\xff\xd8" in head
        chromium = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
        if chromium is None:
            pytest.skip("headless Chromium (/usr/bin/chromium) is not installed")
        shot = tmp_path / "page.png"
        subprocess.run(
            [
                chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                f"--user-data-dir={tmp_path / 'profile'}", "--window-size=640,520",
                f"--screenshot={shot}", url,
            ],
            check=True, capture_output=True, timeout=60,
        )
        img = imageio.imread(shot)[..., :3].astype(int)
        # the phosphene image: bright white and gray spots on black, not an empty page
        assert (img.min(axis=2) > 200).mean() > 0.01
        assert (img.max(axis=2) < 30).mean() > 0.3
    finally:
        out.close()


def test_contract_on_a_tum_recording(navaid_conformance):
    path = shared_data("tum_fr1_desk_9f")
    profile = {
        "name": "phosphene-tum",
        "sensor": {"plugin": "recording", "path": str(path)},
        "outputs": [{"plugin": "phosphene", "mode": "canny-intensity", "sinks": ["png"]}],
    }
    navaid_conformance("phosphene", profile, max_frames=4)


def test_runs_in_a_profile_on_real_frames(navaid_run, tmp_path):
    path = shared_data("tum_fr1_desk_9f")
    profile = {
        "name": "phosphene-tum",
        "sensor": {"plugin": "recording", "path": str(path)},
        "outputs": [{"plugin": "phosphene", "mode": "depth", "sinks": ["mp4", "panel-png"], "preset": "paper-484"}],
    }
    result = navaid_run(profile, out_dir=tmp_path / "run", max_frames=5)
    frames = read_video(tmp_path / "run" / "phosphenes.mp4")
    assert len(frames) == 5 and max(f.max() for f in frames) > 200
    assert len(list((tmp_path / "run" / "panel").glob("*.png"))) == 5
    section = result.report["plugins"]["phosphene"]
    assert section["frames"] == 5 and section["phosphenes"] == 484 and section["files"] == {"mp4": 5, "panel-png": 5}


def test_a_busy_stream_port_is_a_clear_error():
    from navaid import PluginError

    first = PhospheneOutput(PhospheneConfig(sinks=["stream"], port=0), RunContext(out_dir=None))
    first.open()
    try:
        second = PhospheneOutput(PhospheneConfig(sinks=["stream"], port=int(first.stream_url.rstrip("/").rsplit(":", 1)[1])), RunContext(out_dir=None))
        with pytest.raises(PluginError, match="port: 0"):
            second.open()
        second.close()
    finally:
        first.close()
