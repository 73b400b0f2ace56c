"""Closed-loop guidance in simulation: a simulated walker follows the guidance of the previous frame
(`sim` sensor, `walker: follow-guidance`) through dense odometry, Manhattan floor, free space and
floorplan wayfinding to a destination; success = arrived within 0.5 m with no collision (the true
position within 0.2 m of an obstacle or wall). With --drift, the odometry gets 3 % scale error and
2 deg yaw per 10 m (`pose-drift`), run with and without wall matching.

    .venv/bin/python benchmarks/guidance.py [--seeds 10] [--seed 0] [--scenes office,corridor] [--drift] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from navaid.testing import run_profile  # noqa: E402
from navaid.tum import read_trajectory  # noqa: E402

DESTINATIONS = {"office": "far-corner", "corridor": "east-end"}


def export_floorplan(scene: str, seed: int, folder: Path) -> tuple[Path, np.ndarray]:
    path = folder / f"{scene}-{seed}.yaml"
    subprocess.run([sys.executable, "-m", "navaid.cli", "sim", "floorplan", scene, "--seed", str(seed), "--out", str(path)], check=True, capture_output=True)
    plan = yaml.safe_load(path.read_text())
    return path, np.asarray(plan["destinations"][DESTINATIONS[scene]], float)


def closed_loop(scene: str, seed: int, folder: Path, drift: bool = False, wall_matching: bool = True, width: int = 320) -> dict:
    floorplan, goal = export_floorplan(scene, seed, folder)
    f = 525.0 * width / 640
    estimators = [{"plugin": "dense-odometry"}]
    if drift:
        estimators.append({"plugin": "pose-drift", "scale": 0.03, "yaw_deg_per_10m": 2.0})
    profile = {
        "name": f"guidance-{scene}",
        "sensor": {"plugin": "sim", "scene": scene, "seed": seed, "walker": "follow-guidance", "width": width, "height": width * 3 // 4, "fx": f, "fy": f, "max_duration_s": 90},
        "estimators": estimators,
        "scene": [
            {"plugin": "manhattan-floor"},
            {"plugin": "free-space", "max_range_m": 4.5},
            {"plugin": "guidance", "floorplan": str(floorplan), "destination": DESTINATIONS[scene], "wall_matching": wall_matching},
        ],
        "outputs": [{"plugin": "truth-metrics"}],
    }
    out = folder / f"run-{scene}-{seed}-{int(drift)}{int(wall_matching)}"
    t0 = time.perf_counter()
    result = run_profile(profile, out_dir=out)
    wall_s = time.perf_counter() - t0
    _, gt = read_trajectory(out / "groundtruth.tum")
    error = float(np.linalg.norm(gt[-1][:2, 3] - goal))
    metrics = result.report["plugins"]["truth-metrics"]["metrics"]
    arrived = bool(result.report["plugins"]["guidance"].get("arrived"))
    collisions = int(metrics.get("collisions", 0))
    return {
        "scene": scene, "seed": seed, "arrived": arrived, "arrival_error_m": error,
        "collisions": collisions, "clearance_min_m": metrics.get("clearance_min_m"),
        "success": arrived and error <= 0.5 and collisions == 0,
        "frames": result.report["frames"], "ms_per_frame": 1e3 * wall_s / max(1, result.report["frames"]),
        "wall_corrections": result.report["plugins"]["guidance"].get("wall_corrections"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10, help="runs per scene")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--scenes", default="office,corridor", help="comma-separated sim scenes")
    ap.add_argument("--drift", action="store_true", help="also run with injected odometry drift, with and without wall matching")
    ap.add_argument("--width", type=int, default=320, help="sim image width (px); 640 is the Xtion's")
    ap.add_argument("--json", action="store_true", help="print a JSON line last")
    args = ap.parse_args()
    runs, drift_runs = [], []
    with tempfile.TemporaryDirectory(prefix="navaid-guidance-") as tmp:
        folder = Path(tmp)
        for scene in args.scenes.split(","):
            for seed in range(args.seed, args.seed + args.seeds):
                r = closed_loop(scene, seed, folder, width=args.width)
                runs.append(r)
                print(f"{scene:<9} seed {seed:>3}: {'OK  ' if r['success'] else 'FAIL'} arrived={r['arrived']} error {r['arrival_error_m']:.2f} m, "
                      f"collisions {r['collisions']}, clearance {r['clearance_min_m']:.2f} m, {r['frames']} frames, {r['ms_per_frame']:.0f} ms/frame", flush=True)
                if args.drift:
                    with_reset = closed_loop(scene, seed, folder, drift=True, wall_matching=True, width=args.width)
                    without = closed_loop(scene, seed, folder, drift=True, wall_matching=False, width=args.width)
                    drift_runs.append((with_reset, without))
                    print(f"          drift: error with wall matching {with_reset['arrival_error_m']:.2f} m, without {without['arrival_error_m']:.2f} m", flush=True)
    summary = {
        "success_rate": sum(r["success"] for r in runs) / len(runs),
        "collisions": sum(r["collisions"] for r in runs),
        "arrival_error_m": statistics.median(r["arrival_error_m"] for r in runs),
        "arrival_error_no_reset_m": None,
        "per_scene_success": {s: sum(r["success"] for r in runs if r["scene"] == s) / max(1, sum(r["scene"] == s for r in runs)) for s in args.scenes.split(",")},
        "ms_per_frame_median": statistics.median(r["ms_per_frame"] for r in runs),
    }
    if drift_runs:
        summary["arrival_error_drift_m"] = statistics.median(a["arrival_error_m"] for a, _ in drift_runs)
        summary["arrival_error_no_reset_m"] = statistics.median(b["arrival_error_m"] for _, b in drift_runs)
    print(f"success rate {summary['success_rate']:.2f}, collisions {summary['collisions']}, arrival error median {summary['arrival_error_m']:.2f} m")
    if drift_runs:
        print(f"with drift: arrival error median {summary['arrival_error_drift_m']:.2f} m with wall matching, {summary['arrival_error_no_reset_m']:.2f} m without")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
