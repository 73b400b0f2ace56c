"""Profiles: schema from the registry, file:line:col errors, extends, --set, show, schema."""

from __future__ import annotations

import json

import pytest
import yaml

from navaid.profile import ProfileError, load_profile, profile_schema
from tests.conftest import run_navaid


def write(path, text):
    path.write_text(text)
    return path


def errors_of(path, registry, overrides=()):
    with pytest.raises(ProfileError) as info:
        load_profile(path, registry, overrides=list(overrides))
    return info.value.problems


def test_valid_profile_resolves_defaults(tmp_path, memory_registry):
    p = write(tmp_path / "p.yaml", "name: t\nsensor: {plugin: memory, frames: 3}\nestimators: [{plugin: null-estimator}]\n")
    prof = load_profile(p, memory_registry)
    assert prof.sensor.frames == 3 and prof.sensor.period == pytest.approx(1 / 30)
    assert [c.plugin for c in prof.estimators] == ["null-estimator"]
    assert prof.run.mode == "offline"


def test_sensor_only_profile_is_valid(tmp_path, memory_registry):
    p = write(tmp_path / "s.yaml", "sensor: {plugin: memory}\n")
    prof = load_profile(p, memory_registry)
    assert prof.name == "s" and prof.outputs == []


def test_misspelt_plugin_names_file_line_column_and_choices(tmp_path, memory_registry):
    p = write(
        tmp_path / "x.yaml",
        "name: x\nsensor: {plugin: memory}\nscene:\n  - plugin: failng-scene\n",
    )
    problems = errors_of(p, memory_registry)
    assert problems == [
        f"{p}:4:13: unknown scene plugin 'failng-scene' (did you mean 'failing-scene'? valid: failing-scene, needs-floor, sleeping-scene, steering-scene, undeclared-scene)"
    ]


def test_misspelt_key_names_line_and_valid_keys(tmp_path, memory_registry):
    p = write(tmp_path / "x.yaml", "name: x\nsensor:\n  plugin: memory\n  frame: 3\n")
    (problem,) = errors_of(p, memory_registry)
    assert problem.startswith(f"{p}:4:3: unknown key 'frame' for plugin 'memory' (did you mean 'frames'?")
    assert "valid: frames, fail_at, period" in problem


def test_bad_value_and_several_problems_one_line_each(tmp_path, memory_registry):
    p = write(
        tmp_path / "x.yaml",
        "name: x\nsensor: {plugin: memory, frames: -1}\nrun: {mode: fast, speed: 2}\n",
    )
    problems = errors_of(p, memory_registry)
    assert len(problems) == 3
    assert problems[0].startswith(f"{p}:2:34: `sensor.frames` input should be greater than or equal to 0 (got -1)")
    assert any(f"{p}:3:13: `run.mode` must be 'offline' or 'realtime'" in x for x in problems)
    assert f"{p}:3:19: unknown key 'speed' in `run` (valid: mode, max_frames, rate, write_state, in_flight, processes)" in problems


def test_wrong_kind_and_missing_sensor(tmp_path, memory_registry):
    p = write(tmp_path / "x.yaml", "name: x\nsensor: {plugin: null-estimator}\n")
    (problem,) = errors_of(p, memory_registry)
    assert "'null-estimator' is a estimator plugin, not a sensor" in problem
    p = write(tmp_path / "y.yaml", "name: y\noutputs: []\n")
    (problem,) = errors_of(p, memory_registry)
    assert "no `sensor:`" in problem


def test_invalid_yaml_has_position(tmp_path, memory_registry):
    p = write(tmp_path / "x.yaml", "name: x\nsensor: {plugin: memory\n")
    (problem,) = errors_of(p, memory_registry)
    assert problem.startswith(f"{p}:3:1: invalid YAML")


def test_extends_merges_mappings_and_replaces_lists(tmp_path, memory_registry):
    write(
        tmp_path / "base.yaml",
        "name: base\nsensor: {plugin: memory, frames: 5, period: 0.1}\n"
        "estimators: [{plugin: null-estimator}]\noutputs: [{plugin: counting-output}]\nrun: {mode: realtime}\n",
    )
    child = write(
        tmp_path / "sub" / "child.yaml" if (tmp_path / "sub").mkdir() is None else None,
        "extends: ../base.yaml\nname: child\nsensor: {frames: 7}\noutputs: []\n",
    )
    prof = load_profile(child, memory_registry)
    assert prof.name == "child"
    assert prof.sensor.frames == 7 and prof.sensor.period == 0.1
    assert prof.outputs == [] and len(prof.estimators) == 1
    assert prof.run.mode == "realtime"


def test_errors_in_a_child_point_at_the_child(tmp_path, memory_registry):
    write(tmp_path / "base.yaml", "name: base\nsensor: {plugin: memory}\n")
    child = write(tmp_path / "child.yaml", "extends: base.yaml\nsensor:\n  framez: 7\n")
    (problem,) = errors_of(child, memory_registry)
    assert problem.startswith(f"{child}:3:3: unknown key 'framez'")


def test_extends_loop_is_reported(tmp_path, memory_registry):
    write(tmp_path / "a.yaml", "extends: b.yaml\n")
    b = write(tmp_path / "b.yaml", "extends: a.yaml\n")
    (problem,) = errors_of(b, memory_registry)
    assert "loops back" in problem


def test_set_overrides(tmp_path, memory_registry):
    p = write(tmp_path / "p.yaml", "name: t\nsensor: {plugin: memory}\nscene: [{plugin: failing-scene}]\noutputs: [{plugin: counting-output}]\n")
    prof = load_profile(p, memory_registry, overrides=["sensor.frames=4", "outputs.0.seconds=0.5", "run.mode=realtime"])
    assert prof.sensor.frames == 4 and prof.outputs[0].seconds == 0.5 and prof.run.mode == "realtime"
    problems = errors_of(p, memory_registry, ["outputs.0.secnds=1"])
    assert problems[0].startswith("--set outputs.0.secnds=1: unknown key 'secnds' for plugin 'counting-output' (did you mean 'seconds'?")
    assert "scene.3 is not an item of the list (it has 1)" in errors_of(p, memory_registry, ["scene.3.x=1"])[0]
    assert "expected KEY=VALUE" in errors_of(p, memory_registry, ["nonsense"])[0]


def test_schema_has_every_plugin(memory_registry):
    schema = json.dumps(profile_schema(memory_registry))
    for name in ("memory", "null-estimator", "failing-scene", "counting-output"):
        assert f'"{name}"' in schema
    assert "timestamp spacing (s)" in schema


def test_cli_validate_show_schema_and_exit_code_2(tmp_path):
    tum = tmp_path / "tum_fr1_empty"
    tum.mkdir()
    write(tum / "rgb.txt", "# timestamp filename\n")
    write(tum / "depth.txt", "# timestamp filename\n")
    good = write(tmp_path / "good.yaml", f"name: good\nsensor: {{plugin: recording, path: {tum}}}\n")
    bad = write(tmp_path / "bad.yaml", "name: bad\nsensor: {plugin: recordng, path: .}\n")
    out = run_navaid("profile", "validate", str(good))
    assert out.returncode == 0, out.stderr
    out = run_navaid("profile", "validate", str(bad))
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        f"{bad}:2:18: unknown sensor plugin 'recordng' (did you mean 'recording'? valid: "
        + ", ".join(sorted(_sensor_names()))
        + ")"
    ]
    shown = yaml.safe_load(run_navaid("profile", "show", str(good), "--set", "sensor.step=2").stdout)
    assert shown["sensor"] == {"path": str(tum), "format": "auto", "intrinsics": None, "depth_scale": None, "start": 0, "step": 2, "plugin": "recording"}
    schema = json.loads(run_navaid("profile", "schema").stdout)
    assert "sensor" in schema["properties"]
    out = run_navaid("run", str(bad), "--out", str(tmp_path / "o"))
    assert out.returncode == 2 and "did you mean 'recording'" in out.stderr


def _sensor_names():
    from navaid.registry import get_registry

    return get_registry().available("sensor")


def test_extends_with_another_plugin_replaces_the_entry(tmp_path, memory_registry):
    write(tmp_path / "base.yaml", "name: base\nsensor: {plugin: memory, frames: 5}\nscene: [{plugin: failing-scene}]\n")
    child = write(tmp_path / "child.yaml", "extends: base.yaml\nsensor: {plugin: memory}\n")
    assert load_profile(child, memory_registry).sensor.frames == 5
    write(tmp_path / "other.yaml", "name: other\nsensor: {plugin: null-estimator, anything: 1}\n")
    child = write(tmp_path / "child2.yaml", "extends: other.yaml\nsensor: {plugin: memory}\n")
    assert load_profile(child, memory_registry).sensor.frames == 10
