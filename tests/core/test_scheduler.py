"""Scheduler: offline determinism, realtime isolation of slow outputs, faults, run files, signals."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from navaid.pipeline import Pipeline, PipelineError
from navaid.profile import profile_from_dict
from navaid.scheduler import Runner
from navaid.tum import read_trajectory
from tests.core import memory_plugins
from tests.core.conftest import make_distribution


def build(registry, data, out=None):
    prof = profile_from_dict({"name": "t", **data}, registry)
    return Pipeline.build(prof, registry, out_dir=out)


def run(registry, data, out=None, **kw):
    pipeline = build(registry, data, out)
    return Runner(pipeline, out_dir=out, **kw).run(), pipeline


def test_offline_writes_run_files_and_is_deterministic(tmp_path, memory_registry):
    data = {"sensor": {"plugin": "memory", "frames": 40}, "estimators": [{"plugin": "null-estimator"}], "outputs": [{"plugin": "counting-output"}]}
    result, _ = run(memory_registry, data, tmp_path / "a")
    run(memory_registry, data, tmp_path / "b")
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert result.exit_code == 0 and report["frames"] == 40 and report["dropped"] == 0
    assert report["mode"] == "offline" and report["profile"] == "t" and report["errors"] == []
    assert report["fps"] > 0
    for key in ("memory", "null-estimator", "counting-output", "end_to_end"):
        assert set(report["latency_ms"][key]) >= {"p50", "p95", "max"}
    for key in ("memory", "null-estimator", "counting-output"):
        cpu = report["cpu_ms"][key]
        assert cpu["n"] == 40 and 0.0 <= cpu["p50"] <= cpu["max"]

    def strip(path):
        rows = [json.loads(line) for line in path.read_text().splitlines()]
        for r in rows:
            r.pop("timings_ms")
        return rows

    rows = strip(tmp_path / "a" / "state.jsonl")
    assert len(rows) == 40 and rows == strip(tmp_path / "b" / "state.jsonl")
    assert rows[3]["pose"][0][3] == pytest.approx(0.03)
    stamps, poses = read_trajectory(tmp_path / "a" / "trajectory.tum")
    assert len(stamps) == 40 and poses[5][0, 3] == pytest.approx(0.05)
    gt_stamps, _ = read_trajectory(tmp_path / "a" / "groundtruth.tum")
    np.testing.assert_allclose(gt_stamps, stamps, atol=1e-6)


def test_realtime_slow_output_does_not_slow_fast_one(memory_registry):
    data = {
        "sensor": {"plugin": "memory", "frames": 60, "period": 1 / 30},
        "outputs": [{"plugin": "counting-output"}, {"plugin": "counting-output", "seconds": 0.2}],
    }
    result, pipeline = run(memory_registry, data, mode="realtime")
    fast, slow = pipeline.outputs
    assert result.report["frames"] == 60
    assert fast.count >= 57, fast.count
    fast_rate = (len(fast.times) - 1) / (fast.times[-1] - fast.times[0])
    slow_rate = (len(slow.times) - 1) / (slow.times[-1] - slow.times[0])
    assert 27 <= fast_rate <= 33, fast_rate
    assert slow_rate <= 5.5
    assert result.report["dropped_by_output"]["counting-output#2"] >= 40
    assert result.report["dropped_by_output"]["counting-output"] <= 3


def test_raising_scene_is_counted_and_run_goes_on(memory_registry):
    data = {"sensor": {"plugin": "memory", "frames": 10}, "estimators": [{"plugin": "null-estimator"}], "scene": [{"plugin": "failing-scene"}]}
    result, _ = run(memory_registry, data)
    assert result.exit_code == 0 and result.report["frames"] == 10
    assert result.report["error_counts"] == {"failing-scene": 5}
    assert result.report["errors"][0] == {"plugin": "failing-scene", "frame": 1, "error": "ValueError: odd frame"}


def test_undeclared_field_is_a_counted_error(memory_registry):
    result, _ = run(memory_registry, {"sensor": {"plugin": "memory", "frames": 3}, "scene": [{"plugin": "undeclared-scene"}]})
    assert result.report["error_counts"] == {"undeclared-scene": 3}
    assert "does not declare" in result.report["errors"][0]["error"]


@pytest.mark.parametrize("mode", ["offline", "realtime"])
def test_sensor_failure_ends_run_with_outputs_flushed(tmp_path, memory_registry, mode):
    data = {"sensor": {"plugin": "memory", "frames": 20, "fail_at": 5}, "outputs": [{"plugin": "counting-output"}]}
    result, pipeline = run(memory_registry, data, tmp_path, mode=mode)
    assert result.exit_code == 1
    assert result.report["sensor_error"] == "memory sensor unplugged"
    assert result.report["frames"] == 5
    assert pipeline.outputs[0].flushed and pipeline.outputs[0]._closed
    assert (tmp_path / "report.json").exists() and len((tmp_path / "state.jsonl").read_text().splitlines()) == 5


def test_needs_checked_before_first_frame(memory_registry):
    with pytest.raises(PipelineError) as info:
        build(memory_registry, {"sensor": {"plugin": "memory"}, "scene": [{"plugin": "needs-floor"}]})
    assert str(info.value) == (
        "scene plugin 'needs-floor' needs 'floor', which nothing upstream provides "
        "(upstream provides: depth, ground_truth_pose); add one that provides it before it "
        "(e.g. failing-scene, undeclared-scene)"
    )


def test_close_is_idempotent(memory_registry):
    pipeline = build(memory_registry, {"sensor": {"plugin": "memory"}, "outputs": [{"plugin": "counting-output"}]})
    out = pipeline.outputs[0]
    out.open()
    out.close()
    out.flushed = "once"
    out.close()
    assert out.flushed == "once"


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_cleanly_and_flushes(tmp_path, signum, code):
    site = tmp_path / "site"
    site.mkdir()
    make_distribution(site, "navaid-memory", {"memory": "tests.core.memory_plugins"})
    flush = tmp_path / "flushed.txt"
    profile = tmp_path / "p.yaml"
    profile.write_text(
        "name: long\nsensor: {plugin: memory, frames: 100000}\n"
        f"outputs: [{{plugin: counting-output, seconds: 0.01, flush_file: '{flush}'}}]\nrun: {{mode: realtime}}\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), root]), "NAVAID_PLUGINS": "memory,counting-output"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "navaid.cli", "run", str(profile), "--out", str(tmp_path / "out")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    state = tmp_path / "out" / "state.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (state.exists() and state.stat().st_size > 0):
        time.sleep(0.05)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["stopped"] is True and 0 < report["frames"] < 100000
    assert int(flush.read_text()) > 0
    assert "flushing outputs" in err


def test_realtime_plugins_are_pipelined_stages_on_consecutive_frames(memory_registry):
    """A 40 ms estimator and a 40 ms scene plugin on a 50 Hz sensor: run one after the other they
    would manage 12.5 frames/s; as two pipelined stages (a thread each) about 25. Every processed
    frame went through both stages in order, the scene seeing that frame's own pose."""
    from tests.core.memory_plugins import SleepingScene

    SleepingScene.calls.clear()
    data = {
        "sensor": {"plugin": "memory", "frames": 100, "period": 0.02},
        "estimators": [{"plugin": "null-estimator", "seconds": 0.04}],
        "scene": [{"plugin": "sleeping-scene", "seconds": 0.04}],
        "outputs": [{"plugin": "counting-output"}],
    }
    result, _ = run(memory_registry, data, mode="realtime")
    report = result.report
    assert report["fps"] >= 19.0, report["fps"]
    assert report["frames"] == len(SleepingScene.calls) and report["frames"] + report["dropped"] == 100
    indices = [i for _, i, _ in SleepingScene.calls]
    assert indices == sorted(set(indices))
    assert all(abs(x - 0.01 * i) < 1e-12 for _, i, x in SleepingScene.calls)
    assert {t for t, _, _ in SleepingScene.calls} == {"navaid-stage-sleeping-scene"}  # one thread per plugin


@pytest.mark.parametrize("in_flight,low,high", [(1, 6.0, 9.0), (3, 19.0, 27.0)])
def test_in_flight_bounds_the_frames_between_the_stages(memory_registry, in_flight, low, high):
    """Three 40 ms stages on a 50 Hz sensor: one frame at a time gives 1 / 120 ms ≈ 8 frames/s;
    three in flight keep every stage busy (≈ 25 frames/s, one stage's time per frame)."""
    data = {
        "sensor": {"plugin": "memory", "frames": 100, "period": 0.02},
        "estimators": [{"plugin": "null-estimator", "seconds": 0.04}],
        "scene": [{"plugin": "sleeping-scene", "seconds": 0.04}, {"plugin": "sleeping-scene", "seconds": 0.04}],
        "outputs": [{"plugin": "counting-output"}],
        "run": {"in_flight": in_flight},
    }
    result, _ = run(memory_registry, data, mode="realtime")
    assert low <= result.report["fps"] <= high, result.report["fps"]
