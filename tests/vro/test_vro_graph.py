"""The pose graph (GTSAM) and the estimator's graph rules on synthetic measurements."""

from __future__ import annotations

import numpy as np

from navaid import Frame, Intrinsics, RunContext, State
from navaid.tum import read_trajectory
from navaid_plugins.vro_ficp import VroFicpEstimator
from navaid_plugins.vro_ficp.geometry import make_pose, rotation_angle, so3_exp
from navaid_plugins.vro_ficp.pose_graph import PoseGraph


def test_a_loop_edge_pulls_the_drifted_chain_back():
    """A square of four 1 m steps with a biased odometry: the closing edge reduces the end error."""
    biased = make_pose(so3_exp([0, 0, np.pi / 2 + 0.05]), [1.02, 0, 0])
    graph = PoseGraph()
    graph.add_node(0, np.eye(4), prior_sigma=1e-6)
    pose = np.eye(4)
    sig = np.array([0.01] * 3 + [0.02] * 3)
    for i in range(1, 5):
        pose = pose @ biased
        graph.add_node(i, pose)
        graph.add_edge(i - 1, i, biased, sig)
        graph.update()
    dead_reckoning_end = np.linalg.norm(graph.estimate(4)[:3, 3])
    graph.add_edge(0, 4, np.eye(4), sig / 10)  # the loop closes where it started
    graph.update()
    online = graph.estimate(4)
    final = graph.optimize_batch()
    assert np.linalg.norm(online[:3, 3]) < dead_reckoning_end / 5
    assert np.linalg.norm(final[4][:3, 3]) < dead_reckoning_end / 5
    assert graph.error(final) <= graph.error({i: graph.estimate(i) for i in range(5)}) + 1e-9
    np.testing.assert_allclose(final[0], np.eye(4), atol=1e-6)


def test_constant_motion_fallback_and_dead_reckoning_file(tmp_path):
    """Frames with no texture and no valid depth (all beyond the sensor's range) cannot be
    matched: the estimator must go on with constant motion, say so in ``tracking``, and still
    write both trajectories."""
    intr = Intrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    est = VroFicpEstimator(VroFicpEstimator.Config(), RunContext(out_dir=tmp_path))
    est.open()
    outs = []
    for i in range(5):
        frame = Frame(index=i, timestamp=i / 30, intrinsics=intr, color=np.full((48, 64, 3), 128, np.uint8), depth=np.zeros((48, 64), np.float32))
        outs.append(est.process(State(frame)))
    assert outs[0]["tracking"].ok
    assert all(not o["tracking"].ok and o["tracking"].reason.startswith("constant-motion") for o in outs[1:])
    assert all(o["pose_information"].shape == (6, 6) for o in outs[1:])
    result = est.finish()
    assert result["measurements"]["constant-motion"] == 4
    assert sorted(result["poses"]) == list(range(5))
    dr = read_trajectory(tmp_path / "trajectory_dead_reckoning.tum")
    assert len(dr[0]) == 5
    # no measurement ever: constant motion of the identity
    for T in result["poses"].values():
        assert np.linalg.norm(T[:3, 3]) < 1e-6 and rotation_angle(T[:3, :3]) < 1e-6
