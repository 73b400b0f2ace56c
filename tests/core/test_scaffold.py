"""`navaid plugin new`: a scaffolded plugin of every kind, pip-installed into a target folder on
PYTHONPATH, is listed by `navaid plugins --json` with status ok, runs in a profile, and its own
generated tests (which use navaid's pytest plugin) pass."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.conftest import run_navaid


@pytest.mark.parametrize("kind", ["sensor", "estimator", "scene", "output"])
def test_scaffolded_plugin_installs_lists_runs_and_passes_its_tests(tmp_path, kind):
    name = f"demo-{kind}"
    out = run_navaid("plugin", "new", name, "--kind", kind, "--dir", str(tmp_path))
    assert out.returncode == 0, out.stderr
    package = tmp_path / f"navaid-{name}"
    target = tmp_path / "target"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(target), str(package)],
        check=True, capture_output=True, text=True, timeout=300,
    )
    env = {"PYTHONPATH": os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")])}
    rows = json.loads(run_navaid("plugins", "--json", env=env).stdout)
    mine = [r for r in rows if r["name"] == name]
    assert mine and mine[0]["status"] == "ok" and mine[0]["kind"] == kind, mine

    tests = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(package / "tests")],
        capture_output=True, text=True, timeout=600, env={**os.environ, **env}, cwd=tmp_path,
    )
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert "2 passed" in tests.stdout


def test_bad_names_are_refused(tmp_path):
    out = run_navaid("plugin", "new", "Door_Finder", "--kind", "scene", "--dir", str(tmp_path))
    assert out.returncode == 2 and "not kebab-case" in out.stderr
    run_navaid("plugin", "new", "door", "--kind", "scene", "--dir", str(tmp_path))
    out = run_navaid("plugin", "new", "door", "--kind", "scene", "--dir", str(tmp_path))
    assert out.returncode == 2 and "already exists" in out.stderr
