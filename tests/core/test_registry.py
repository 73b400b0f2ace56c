"""Registry: entry points, guarded loading, duplicates, NAVAID_PLUGINS."""

from __future__ import annotations

import json
import os
from pathlib import Path

from tests.core.conftest import make_distribution

from tests.conftest import run_navaid

HERE = Path(__file__).resolve().parent


def _third_party(tmp_path: Path) -> dict[str, str]:
    """A distribution with a working plugin module, one that fails to import, and one that
    re-registers the built-in name `recording`."""
    pkg = tmp_path / "site"
    pkg.mkdir()
    (pkg / "thirdparty_good.py").write_text(
        "from navaid import Output, PluginConfig, hookimpl\n"
        "class Hello(Output):\n"
        "    '''Says hello.'''\n"
        "    name = 'hello'\n"
        "    def emit(self, state):\n"
        "        return None\n"
        "@hookimpl\n"
        "def navaid_register_plugins(register):\n"
        "    register(Hello)\n"
    )
    (pkg / "thirdparty_broken.py").write_text("raise ImportError('libfoo.so.1: cannot open shared object file')\n")
    (pkg / "thirdparty_dup.py").write_text(
        "from navaid import Sensor, hookimpl\n"
        "class Dup(Sensor):\n"
        "    name = 'recording'\n"
        "@hookimpl\n"
        "def navaid_register_plugins(register):\n"
        "    register(Dup)\n"
    )
    make_distribution(
        pkg,
        "navaid-thirdparty",
        {"hello": "thirdparty_good", "broken-driver": "thirdparty_broken", "zz-dup": "thirdparty_dup"},
    )
    return {"PYTHONPATH": os.pathsep.join([str(pkg), os.environ.get("PYTHONPATH", "")])}


def test_builtin_recording_is_listed_ok():
    out = run_navaid("plugins", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    assert rows["recording"]["status"] == "ok"
    assert rows["recording"]["kind"] == "sensor"
    assert rows["recording"]["source"] == "navaid: navaid_plugins.recording"
    for row in rows.values():
        assert set(row) >= {"name", "kind", "status", "error", "source", "version"}


def test_failing_import_is_unavailable_and_others_load(tmp_path):
    env = _third_party(tmp_path)
    out = run_navaid("plugins", "--json", env=env)
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    by_name = {}
    for r in rows:
        by_name.setdefault(r["name"], []).append(r)
    broken = by_name["broken-driver"][0]
    assert broken["status"] == "unavailable"
    assert "libfoo.so.1" in broken["error"]
    assert by_name["hello"][0]["status"] == "ok"
    assert any(r["status"] == "ok" for r in by_name["recording"])


def test_duplicate_name_rejected_with_both_sources(tmp_path):
    env = _third_party(tmp_path)
    rows = json.loads(run_navaid("plugins", "--json", env=env).stdout)
    dup = [r for r in rows if r["name"] == "recording" and r["status"] == "unavailable"]
    assert len(dup) == 1
    assert "navaid_plugins.recording" in dup[0]["error"] and "thirdparty_dup" in dup[0]["error"]
    ok = [r for r in rows if r["name"] == "recording" and r["status"] == "ok"]
    assert ok[0]["source"] == "navaid: navaid_plugins.recording"


def test_unavailable_plugin_in_profile_is_a_clear_error(tmp_path):
    env = _third_party(tmp_path)
    profile = tmp_path / "p.yaml"
    profile.write_text("name: p\nsensor: {plugin: recording, path: .}\noutputs:\n  - plugin: broken-driver\n")
    out = run_navaid("profile", "validate", str(profile), env=env)
    assert out.returncode == 2
    assert f"{profile}:4:13: plugin 'broken-driver' is unavailable" in out.stderr
    assert "libfoo.so.1" in out.stderr


def test_navaid_plugins_env_restricts_loading(tmp_path):
    env = {**_third_party(tmp_path), "NAVAID_PLUGINS": "recording,hello"}
    rows = json.loads(run_navaid("plugins", "--json", env=env).stdout)
    assert sorted(r["name"] for r in rows) == ["hello", "recording"]
    assert all(r["status"] == "ok" for r in rows)


def test_registry_api_get_errors(memory_registry):
    import pytest

    from navaid.registry import PluginUnavailable

    assert memory_registry.get("memory", "sensor").name == "memory"
    with pytest.raises(PluginUnavailable, match="unknown plugin 'nope'"):
        memory_registry.get("nope")
    with pytest.raises(PluginUnavailable, match="is a sensor, not a output"):
        memory_registry.get("memory", "output")


def _python(code: str, env: dict[str, str]) -> str:
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_profile_imports_only_the_plugins_it_names(tmp_path):
    """Validating a profile of `recording` + `hello` imports those two entry points, not the
    other built-ins (open3d, gtsam, depthai stay unimported) nor the broken one."""
    env = _third_party(tmp_path)
    profile = tmp_path / "p.yaml"
    profile.write_text("name: p\nsensor: {plugin: recording, path: .}\noutputs:\n  - plugin: hello\n")
    code = (
        "import sys, json\n"
        "from navaid.registry import Registry\n"
        "from navaid.profile import load_profile\n"
        "reg = Registry.load()\n"
        f"load_profile({str(profile)!r}, reg)\n"
        "mods = [m for m in ('navaid_plugins.recording', 'thirdparty_good', 'navaid_plugins.sim', "
        "'navaid_plugins.vro_ficp', 'navaid_plugins.depthai_sensor', 'thirdparty_broken', 'open3d', 'gtsam') if m in sys.modules]\n"
        "print(json.dumps(mods))\n"
    )
    assert json.loads(_python(code, env)) == ["navaid_plugins.recording", "thirdparty_good"]


def test_an_unknown_name_still_lists_every_valid_choice(tmp_path):
    env = _third_party(tmp_path)
    profile = tmp_path / "p.yaml"
    profile.write_text("name: p\nsensor: {plugin: recording, path: .}\noutputs:\n  - plugin: helo\n")
    out = run_navaid("profile", "validate", str(profile), env=env)
    assert out.returncode == 2
    assert "unknown output plugin 'helo' (did you mean 'hello'?" in out.stderr
    assert "phosphene" in out.stderr and "speech" in out.stderr


def test_the_entry_point_of_a_plugins_own_name_wins_a_duplicate(tmp_path):
    """`aa-dup` sorts before `recording` and re-registers `recording`: the built-in (whose entry
    point is named `recording`) wins both in a lazy lookup and in the full listing."""
    env = _third_party(tmp_path)
    site = Path(env["PYTHONPATH"].split(os.pathsep)[0])
    (site / "navaid_thirdparty-0.1.dist-info" / "entry_points.txt").write_text(
        "[navaid]\nhello = thirdparty_good\naa-dup = thirdparty_dup\n"
    )
    code = (
        "from navaid.registry import Registry\n"
        "lazy = Registry.load().get('recording', 'sensor').__module__\n"
        "full = Registry.load().load_all().get('recording', 'sensor').__module__\n"
        "print(lazy, full)\n"
    )
    assert _python(code, env).split() == ["navaid_plugins.recording", "navaid_plugins.recording"]
    rows = json.loads(run_navaid("plugins", "--json", env=env).stdout)
    dup = [r for r in rows if r["name"] == "recording" and r["status"] == "unavailable"]
    assert len(dup) == 1 and "thirdparty_dup" in dup[0]["source"]
