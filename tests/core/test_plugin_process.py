"""``run: {processes: [...]}``: plugins in child processes give the same run as in one process;
their faults count as in one process; a sensor's errors and its death end the run cleanly; fed-back
state reaches a sensor in its process."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from navaid.pipeline import Pipeline
from navaid.profile import profile_from_dict
from navaid.registry import Registry
from navaid.scheduler import Runner
from navaid.pipeline import PipelineError
from navaid.plugin_process import _Proxy
from navaid.tum import read_trajectory
from tests.core import memory_plugins

ROOT = Path(__file__).resolve().parents[2]


def _run(registry, data, out, processes=(), mode="offline", **kw):
    data = {"name": "t", **data, "run": {"processes": list(processes)}}
    pipeline = Pipeline.build(profile_from_dict(data, registry), registry, out_dir=out)
    assert {pipeline.label(p) for p in pipeline.plugins() if isinstance(p, _Proxy)} == set(processes)
    return Runner(pipeline, out_dir=out, mode=mode, **kw).run(), pipeline


def _states(out) -> list[dict]:
    """state.jsonl without the timings."""
    rows = [json.loads(line) for line in (out / "state.jsonl").read_text().splitlines()]
    return [{k: v for k, v in row.items() if k != "timings_ms"} for row in rows]


MEMORY = {
    "sensor": {"plugin": "memory", "frames": 12},
    "estimators": [{"plugin": "null-estimator"}],
    "outputs": [{"plugin": "counting-output"}],
}


@pytest.mark.parametrize("mode", ["offline", "realtime"])
def test_same_run_as_in_one_process(tmp_path, memory_registry, mode):
    everything = ["memory", "null-estimator", "counting-output"]
    one, _ = _run(memory_registry, MEMORY, tmp_path / "one", mode=mode)
    child, pipeline = _run(memory_registry, MEMORY, tmp_path / "child", everything, mode=mode)
    assert child.exit_code == 0 and child.frames == one.frames == 12 and child.report["errors"] == []
    assert _states(tmp_path / "child") == _states(tmp_path / "one")
    (ta, a), (tb, b) = read_trajectory(tmp_path / "one" / "trajectory.tum"), read_trajectory(tmp_path / "child" / "trajectory.tum")
    assert np.array_equal(ta, tb) and np.allclose(a, b)
    assert pipeline.sensor.name == "memory" and pipeline.sensor.expected_frames() == 12
    for plugin in pipeline.plugins():
        assert not plugin._child.process.is_alive() and plugin._child.process.exitcode == 0
    assert set(child.report["cpu_ms"]) == set(one.report["cpu_ms"])


def test_faults_in_a_child_count_as_in_one_process(memory_registry):
    data = {"sensor": {"plugin": "memory", "frames": 6}, "estimators": [{"plugin": "null-estimator"}],
            "scene": [{"plugin": "failing-scene"}]}
    one, _ = _run(memory_registry, data, None)
    child, _ = _run(memory_registry, data, None, ["failing-scene"])
    assert child.report["error_counts"] == one.report["error_counts"] == {"failing-scene": 3}
    assert child.report["errors"] == one.report["errors"]
    assert child.report["errors"][0] == {"plugin": "failing-scene", "frame": 1, "error": "ValueError: odd frame"}


def test_a_name_that_is_not_a_plugin_of_the_profile_is_refused(memory_registry):
    data = {"name": "t", **MEMORY, "run": {"processes": ["memory", "gmm-recognizer"]}}
    with pytest.raises(PipelineError) as err:
        Pipeline.build(profile_from_dict(data, memory_registry), memory_registry)
    assert str(err.value) == ("run.processes names 'gmm-recognizer', which is not a plugin of this profile "
                              "(its plugins: memory, null-estimator, counting-output)")


@pytest.mark.parametrize("mode", ["offline", "realtime"])
def test_sensor_error_in_the_child_ends_the_run_with_outputs_flushed(tmp_path, memory_registry, mode):
    data = {**MEMORY, "sensor": {"plugin": "memory", "frames": 20, "fail_at": 5}}
    result, pipeline = _run(memory_registry, data, tmp_path, ["memory"], mode=mode)
    assert result.exit_code == 1
    assert result.report["sensor_error"] == "memory sensor unplugged"
    assert result.report["frames"] == 5
    assert pipeline.outputs[0].flushed
    assert len((tmp_path / "state.jsonl").read_text().splitlines()) == 5


def _run_and_kill(registry, data, out, name: str):
    """A realtime run with plugin ``name`` in a child process, killed (SIGKILL) after 5 frames."""
    pipeline = Pipeline.build(profile_from_dict({"name": "t", **data, "run": {"processes": [name]}}, registry),
                              registry, out_dir=out)
    runner = Runner(pipeline, out_dir=out, mode="realtime")
    done: dict = {}
    thread = threading.Thread(target=lambda: done.setdefault("result", runner.run()))
    thread.start()
    deadline = time.monotonic() + 30
    while runner.frames < 5 and time.monotonic() < deadline:
        time.sleep(0.02)
    (victim,) = [p for p in pipeline.plugins() if pipeline.label(p) == name]
    os.kill(victim._child.process.pid, signal.SIGKILL)
    thread.join(timeout=60)
    assert not thread.is_alive()
    return done["result"], pipeline


def test_a_killed_sensor_process_is_reported_and_the_run_ends_cleanly(tmp_path, memory_registry):
    data = {**MEMORY, "sensor": {"plugin": "memory", "frames": 3000}}  # 100 s at 30 Hz, realtime
    result, pipeline = _run_and_kill(memory_registry, data, tmp_path, "memory")
    assert result.exit_code == 1
    assert result.report["sensor_error"] == "the memory process ended unexpectedly (exit code -9)"
    assert 5 <= result.frames < 3000
    assert pipeline.outputs[0].flushed
    assert len((tmp_path / "state.jsonl").read_text().splitlines()) == result.frames


def test_a_killed_stage_process_is_a_counted_fault_and_the_run_goes_on(tmp_path, memory_registry):
    data = {**MEMORY, "sensor": {"plugin": "memory", "frames": 90}}  # 3 s at 30 Hz, realtime
    result, _ = _run_and_kill(memory_registry, data, tmp_path, "null-estimator")
    assert result.exit_code == 0 and result.report["sensor_error"] is None
    assert result.frames + result.report["dropped"] == 90
    assert 0 < result.report["error_counts"]["null-estimator"] < result.frames
    assert result.report["errors"][0]["error"] == "PluginProcessEnded: the null-estimator process ended unexpectedly (exit code -9)"


def test_a_sensor_that_cannot_open_in_the_child_says_why(tmp_path):
    recording = pytest.importorskip("navaid_plugins.recording", reason="the recording sensor")
    registry = Registry.from_modules(memory_plugins, recording)
    gone = tmp_path / "gone.mcap"
    gone.write_bytes((ROOT / "recordings" / "tum_fr1_rpy.mcap").read_bytes()[:1 << 20])
    data = {"name": "t", "sensor": {"plugin": "recording", "path": str(gone)}, "outputs": [{"plugin": "counting-output"}],
            "run": {"processes": ["recording"]}}
    pipeline = Pipeline.build(profile_from_dict(data, registry), registry, out_dir=tmp_path / "out")
    gone.unlink()  # removed between the check and the start: the child's open fails
    result = Runner(pipeline, out_dir=tmp_path / "out").run()
    assert result.exit_code == 1 and result.frames == 0
    assert "gone.mcap" in result.report["sensor_error"]
    assert not pipeline.sensor._child.process.is_alive()


def test_sim_walker_in_a_process_follows_fed_back_guidance(tmp_path):
    """The sim's follow-guidance walker in the child steers by the guidance of the frames the
    parent processed: the same ground-truth walk as in one process, and not a straight one."""
    sim = pytest.importorskip("navaid_plugins.sim", reason="the sim sensor")
    registry = Registry.from_modules(memory_plugins, sim)
    data = {
        "sensor": {"plugin": "sim", "scene": "corridor", "mode": "tof", "walker": "follow-guidance", "frames": 20},
        "scene": [{"plugin": "steering-scene", "heading_deg": 35.0}],
        "outputs": [{"plugin": "counting-output"}],
    }
    one, _ = _run(registry, data, tmp_path / "one")
    child, pipeline = _run(registry, data, tmp_path / "child", ["sim", "steering-scene"])
    assert one.exit_code == child.exit_code == 0 and one.frames == child.frames == 20
    assert one.report["errors"] == child.report["errors"] == []
    _, a = read_trajectory(tmp_path / "one" / "groundtruth.tum")
    _, b = read_trajectory(tmp_path / "child" / "groundtruth.tum")
    assert len(b) == 20 and np.allclose(a, b, atol=1e-9)
    heading = np.degrees(np.arctan2(*(b[-1][:2, 3] - b[-5][:2, 3])[::-1]))
    start = np.degrees(np.arctan2(*(b[1][:2, 3] - b[0][:2, 3])[::-1]))
    assert abs(heading - start) > 10  # it turned towards the fed-back 35°
    assert child.report["sensor"]["scene"] == "corridor" and child.report["sensor"]["frames"] == 20
