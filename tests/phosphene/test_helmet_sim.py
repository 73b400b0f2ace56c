"""`navaid run profiles/helmet-sim.yaml`: the whole helmet pipeline on the simulated corridor
(sim → dense odometry → Manhattan floor → free space → phosphenes) writes an MP4 whose chess floor
slides with the walk and stands still when the walker does (measured on the pattern's phase)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from navaid_plugins.phosphene import PhospheneConfig, PhospheneRenderer

from .test_output import circular_error, pattern_phase, read_video

pytest.importorskip("navaid_plugins.sim", reason="the profile's sensor is the sim")
pytestmark = pytest.mark.slow

PROFILE = Path(__file__).resolve().parents[2] / "profiles" / "helmet-sim.yaml"


def run_and_measure(navaid_run, tmp_path: Path, frames: int, overrides: list[str]):
    if not PROFILE.exists():
        pytest.skip(f"{PROFILE} is absent")
    out = tmp_path / "run"
    navaid_run(PROFILE, out_dir=out, mode="offline", max_frames=frames, overrides=overrides)
    states = [json.loads(line) for line in (out / "state.jsonl").read_text().splitlines()]
    video = read_video(out / "phosphenes.mp4")
    assert len(video) == len(states) == frames
    renderer = PhospheneRenderer(PhospheneConfig(mode="chess-floor", preset="paper-1862", focal_px=525))
    phases, cx, gt_x = [], [], []
    for image, s in zip(video, states):
        T = np.asarray(s["world_from_camera"])
        phases.append(pattern_phase(image, renderer, T, np.asarray(s["floor"]["plane_abs"])))
        cx.append(T[0, 3])
        gt_x.append(np.asarray(s["ground_truth_pose"])[0, 3])
    return np.array(phases), np.array(cx), np.array(gt_x)


def test_chess_floor_slides_with_the_walk(navaid_run, tmp_path):
    phases, cx, gt_x = run_and_measure(navaid_run, tmp_path, 24, [])
    assert abs(gt_x[-1] - gt_x[0]) > 0.6  # the walker went most of a metre
    # the floor is fixed in the absolute frame: its phase follows the camera's estimated x
    anchored = [circular_error(p, x) <= 0.04 for p, x in zip(phases, cx)]
    assert np.mean(anchored) >= 0.9, list(zip(phases.round(3), cx.round(3)))
    # and the estimated motion is the true one: the phase advanced by the true displacement
    travelled = [circular_error(p - phases[0], abs(g - gt_x[0])) <= 0.06 for p, g in zip(phases, gt_x)]
    assert np.mean(travelled) >= 0.9, list(zip(phases.round(3), (gt_x - gt_x[0]).round(3)))
    assert max(circular_error(p, phases[0]) for p in phases) > 0.4


def test_chess_floor_stays_when_the_walker_stands(navaid_run, tmp_path):
    phases, cx, gt_x = run_and_measure(navaid_run, tmp_path, 12, ["sensor.trajectory=still"])
    assert np.ptp(gt_x) < 0.05
    assert max(circular_error(p, phases[0]) for p in phases) <= 0.03, phases.round(3)
