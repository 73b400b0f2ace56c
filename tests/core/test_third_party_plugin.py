"""The README's third-party plugin example: pip-installed into a target folder on PYTHONPATH, it is
listed by `navaid plugins` and runs in a profile."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from tests.conftest import ROOT, run_navaid

EXAMPLE = ROOT / "examples" / "navaid-nearest"


def _tiny_tum(folder: Path, frames: int = 4) -> None:
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    rgb, dep = ["# timestamp filename"], ["# timestamp filename"]
    for i in range(frames):
        t = 100.0 + i / 30
        cv2.imwrite(str(folder / "rgb" / f"{t:.6f}.png"), np.full((48, 64, 3), 40 * i, np.uint8))
        depth = np.full((48, 64), int((2.0 - 0.3 * i) * 5000), np.uint16)
        cv2.imwrite(str(folder / "depth" / f"{t + 0.005:.6f}.png"), depth)
        rgb.append(f"{t:.6f} rgb/{t:.6f}.png")
        dep.append(f"{t + 0.005:.6f} depth/{t + 0.005:.6f}.png")
    (folder / "rgb.txt").write_text("\n".join(rgb) + "\n")
    (folder / "depth.txt").write_text("\n".join(dep) + "\n")


def test_example_plugin_installs_lists_and_runs(tmp_path):
    target = tmp_path / "target"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(target), str(EXAMPLE)],
        check=True, capture_output=True, text=True, timeout=300,
    )
    env = {"PYTHONPATH": os.pathsep.join([str(target), os.environ.get("PYTHONPATH", "")])}
    rows = {r["name"]: r for r in json.loads(run_navaid("plugins", "--json", env=env).stdout)}
    assert rows["nearest-ahead"]["status"] == "ok"
    assert rows["nearest-ahead"]["source"] == "navaid-nearest: navaid_nearest"
    assert rows["nearest-ahead"]["version"] == "0.1.0"

    tum = tmp_path / "walk_fr1"
    _tiny_tum(tum)
    profile = tmp_path / "nearest.yaml"
    profile.write_text(f"name: nearest\nsensor: {{plugin: recording, path: {tum}, intrinsics: {{width: 64, height: 48, fx: 50, fy: 50, cx: 32, cy: 24}}}}\nscene: [{{plugin: nearest-ahead, warn_below_m: 1.5}}]\n")
    out = run_navaid("run", str(profile), "--out", str(tmp_path / "run"), env=env)
    assert out.returncode == 0, out.stderr
    states = [json.loads(line) for line in (tmp_path / "run" / "state.jsonl").read_text().splitlines()]
    assert [round(s["nearest.distance_m"], 3) for s in states] == [2.0, 1.7, 1.4, 1.1]
    assert [s["nearest.warning"] for s in states] == [False, False, True, True]
