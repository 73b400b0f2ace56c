"""dense-odometry on rendered scenes with known SE(3) motion."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import ImuSample, RunContext, State
from navaid_plugins.dense_odometry.plugin import DenseOdometry, _gyro_rotation
from navaid_plugins.dense_odometry.pyramid import level_count
from navaid_plugins.dense_odometry.solver import se3_exp, se3_log

from .rendered_scene import QVGA, TOF, VGA, rendered_frame, pose_error

#: (υ m, ω rad) twists of the second frame relative to the first: pure rotation about a
#: non-optical axis, pure translation, and a mixed hand-held-like motion
MOTIONS = {
    "rotation": np.array([0.0, 0.0, 0.0, np.radians(2.5), np.radians(-1.5), np.radians(1.0)]),
    "translation": np.array([0.03, -0.02, 0.04, 0.0, 0.0, 0.0]),
    "mixed": np.array([0.02, -0.01, 0.015, np.radians(1.5), np.radians(-2.0), np.radians(1.0)]),
}


def _odometry(**config) -> DenseOdometry:
    plugin = DenseOdometry(DenseOdometry.Config(**config), RunContext())
    plugin.open()
    return plugin


@pytest.fixture(scope="module")
def first_qvga():
    return rendered_frame(0, np.eye(4), QVGA)


@pytest.mark.parametrize("motion", MOTIONS)
def test_known_motion_recovered_qvga(first_qvga, motion):
    T_true = se3_exp(MOTIONS[motion])
    plugin = _odometry()
    first = plugin.process(State(first_qvga))
    np.testing.assert_allclose(first["pose"], np.eye(4))
    out = plugin.process(State(rendered_frame(1, T_true, QVGA)))
    dt, dr = pose_error(out["pose"], T_true)
    assert out["tracking"].ok
    assert dt < 1e-3 and dr < 0.1, f"{motion}: {dt * 1e3:.3f} mm, {dr:.4f} deg"


@pytest.fixture(scope="module")
def vga_pair():
    T_true = se3_exp(MOTIONS["mixed"])
    return rendered_frame(0, np.eye(4), VGA), rendered_frame(1, T_true, VGA), T_true


@pytest.mark.slow
@pytest.mark.parametrize(
    "config, bound_m, bound_deg",
    [
        # rendered silhouettes are perfectly sharp in depth while intensity mixes both surfaces;
        # without the silhouette pixels: measured 0.19 mm, 0.004 deg
        ({"skip_depth_edges": True}, 1e-3, 0.1),
        # the defaults keep them (they help on real data); the Student-t weights (ν = 2) discount
        # their mixed intensities: measured 0.49 mm, 0.004 deg (1.37 mm with ν = 5)
        ({}, 1e-3, 0.03),
    ],
    ids=["skip-depth-edges", "defaults"],
)
def test_known_motion_recovered_vga(vga_pair, config, bound_m, bound_deg):
    first, second, T_true = vga_pair
    plugin = _odometry(**config)
    plugin.process(State(first))
    out = plugin.process(State(second))
    dt, dr = pose_error(out["pose"], T_true)
    assert dt < bound_m and dr < bound_deg, f"{dt * 1e3:.3f} mm, {dr:.4f} deg"
    info = out["pose_information"]
    assert info.shape == (6, 6)
    np.testing.assert_allclose(info, info.T, rtol=1e-9, atol=1e-9 * np.abs(info).max())
    assert np.linalg.eigvalsh(info).min() > 0


def test_tof_amplitude_176x144():
    """No colour: the photometric residual runs on the ToF amplitude (Frame.gray)."""
    assert level_count(TOF.width, TOF.height) == 3
    T_true = se3_exp(MOTIONS["mixed"])
    plugin = _odometry()
    first = rendered_frame(0, np.eye(4), TOF, as_amplitude=True)
    assert first.color is None
    plugin.process(State(first))
    out = plugin.process(State(rendered_frame(1, T_true, TOF, as_amplitude=True)))
    dt, dr = pose_error(out["pose"], T_true)
    assert out["tracking"].ok
    assert dt < 1e-3 and dr < 0.1, f"{dt * 1e3:.3f} mm, {dr:.4f} deg"


def test_tof_amplitude_scale_fixed_for_the_run():
    """A bright reflector (1 % of the pixels, 4× the scene's brightest) enters the second ToF
    frame: with one amplitude scale for the run it is an outlier patch (measured 0.46 mm,
    0.007 deg); rescaling each frame by its own percentile would dim the whole frame 4× (lost)."""
    T_true = se3_exp(MOTIONS["mixed"])
    first = rendered_frame(0, np.eye(4), TOF, as_amplitude=True)
    second = rendered_frame(1, T_true, TOF, as_amplitude=True)
    second.amplitude[:12, :24] = 4.0 * float(np.percentile(first.amplitude, 99.5))
    plugin = _odometry()
    plugin.process(State(first))
    out = plugin.process(State(second))
    dt, dr = pose_error(out["pose"], T_true)
    assert out["tracking"].ok
    assert dt < 1e-3 and dr < 0.1, f"{dt * 1e3:.3f} mm, {dr:.4f} deg"


def _walk(n: int) -> list[np.ndarray]:
    """T_world_camera of a smooth hand-held-like motion: 1.2 deg and 8 mm per frame."""
    step = se3_exp(np.array([0.006, -0.002, 0.005, np.radians(0.4), np.radians(-1.0), np.radians(0.5)]))
    poses = [np.eye(4)]
    for _ in range(n - 1):
        poses.append(poses[-1] @ step)
    return poses


@pytest.fixture(scope="module")
def walk_frames():
    return [rendered_frame(i, T, QVGA) for i, T in enumerate(_walk(7))]


def _blank(frame):
    frame.color = np.zeros_like(frame.color)
    frame.depth = np.zeros_like(frame.depth)


def _garbage(frame):
    rng = np.random.default_rng(7)
    frame.color = rng.integers(0, 256, frame.color.shape, dtype=np.uint8)
    frame.depth = rng.uniform(0.5, 4.0, frame.depth.shape).astype(np.float32)


def _track(frames, **config):
    context = RunContext()
    plugin = DenseOdometry(DenseOdometry.Config(**config), context)
    plugin.open()
    return plugin, context, [plugin.process(State(f)) for f in frames]


#: drift over the 7-frame walk with the defaults (keyframes every ~2 frames): measured 0.74 mm, 0.010 deg
WALK_DRIFT_M, WALK_DRIFT_DEG = 1.5e-3, 0.03


@pytest.mark.parametrize("spoil", [_blank, _garbage], ids=["blank", "garbage"])
def test_tracking_loss_reported_and_no_jump(walk_frames, spoil):
    bad = 3
    frames = [rendered_frame(f.index, f.ground_truth_pose, QVGA) if i == bad else f for i, f in enumerate(walk_frames)]
    spoil(frames[bad])
    _, _, clean = _track(walk_frames)
    plugin, context, outs = _track(frames)
    assert not outs[bad]["tracking"].ok and outs[bad]["tracking"].reason
    assert np.all(outs[bad]["pose_information"] == 0)
    assert all(o["tracking"].ok for i, o in enumerate(outs) if i != bad)
    assert context.report["lost_frames"] == [bad]
    assert sum(context.report["tracking_losses"].values()) == 1
    # the lost frame is extrapolated close to the truth; the next good frames are measured again,
    # within 1 mm / 0.1 deg of where the run without the spoilt frame puts them (no jump)
    dt, dr = pose_error(outs[bad]["pose"], frames[bad].ground_truth_pose)
    assert dt < 0.005 and dr < 0.5
    for i in range(bad + 1, len(frames)):
        dt, dr = pose_error(outs[i]["pose"], clean[i]["pose"])
        assert dt < 1e-3 and dr < 0.1, f"frame {i}: {dt * 1e3:.3f} mm, {dr:.4f} deg from the clean run"
        dt, dr = pose_error(outs[i]["pose"], frames[i].ground_truth_pose)
        assert dt < WALK_DRIFT_M and dr < WALK_DRIFT_DEG, f"frame {i}: {dt * 1e3:.3f} mm, {dr:.4f} deg"
    summary = plugin.finish()
    assert summary["lost_frames"] == [bad]


@pytest.mark.parametrize("max_rotation_deg, keyframes", [(2.0, (3, 5)), (30.0, (1, 1))])
def test_keyframe_policy_switches_on_rotation(walk_frames, max_rotation_deg, keyframes):
    """1.2 deg per frame: a 2 deg threshold takes a keyframe every other frame; with 30 deg (and the
    other criteria far away) the first frame stays the keyframe for the whole walk."""
    plugin, context, outs = _track(walk_frames, keyframe_max_rotation_deg=max_rotation_deg, keyframe_max_translation=1.0, keyframe_min_overlap=0.1)
    assert outs[0]["tracking"].keyframe
    assert keyframes[0] <= context.report["keyframes"] <= keyframes[1]
    for o, f in zip(outs, walk_frames):
        dt, dr = pose_error(o["pose"], f.ground_truth_pose)
        assert o["tracking"].ok
        assert dt < WALK_DRIFT_M and dr < WALK_DRIFT_DEG, f"frame {f.index}: {dt * 1e3:.3f} mm, {dr:.4f} deg"


def test_se3_exp_log_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(20):
        xi = np.concatenate([rng.normal(0, 0.5, 3), rng.normal(0, 0.8, 3)])
        np.testing.assert_allclose(se3_log(se3_exp(xi)), xi, atol=1e-9)


def test_gyro_rotation_integrates_constant_rate():
    omega = np.array([0.3, -1.2, 0.5])  # rad/s, camera frame
    frame = rendered_frame(1, np.eye(4), TOF, timestamp=1 / 30)
    frame.imu = [ImuSample(t, gyro=tuple(omega)) for t in np.linspace(0.004, 0.03, 5)]
    R = _gyro_rotation(frame, 0.0)
    np.testing.assert_allclose(R, se3_exp(np.concatenate([np.zeros(3), omega / 30]))[:3, :3], atol=1e-12)
    assert _gyro_rotation(frame, None) is None


def test_gyro_prior_recovers_a_fast_rotation_from_rest():
    """12.5 deg in one frame from rest: the constant-velocity prior (zero) lands in a wrong
    minimum, which the tracker reports as a loss ("jump"); the gyro samples' rotation as the prior
    recovers it (measured 0.07 mm, 0.002 deg)."""
    omega = np.radians([3.0, -12.0, 2.0]) * 30  # rad/s, held for 1/30 s
    T_true = se3_exp(np.concatenate([[0.01, 0.0, 0.005], omega / 30]))
    first = rendered_frame(0, np.eye(4), QVGA)
    second = rendered_frame(1, T_true, QVGA)
    second.imu = [ImuSample(t, gyro=tuple(omega)) for t in np.linspace(0.005, 1 / 30, 6)]
    blind = _odometry(use_gyro=False)
    blind.process(State(first))
    out = blind.process(State(second))
    assert not out["tracking"].ok and out["tracking"].reason == "jump"
    guided = _odometry()
    guided.process(State(first))
    out = guided.process(State(second))
    dt, dr = pose_error(out["pose"], T_true)
    assert out["tracking"].ok
    assert dt < 1e-3 and dr < 0.05, f"{dt * 1e3:.3f} mm, {dr:.4f} deg"
