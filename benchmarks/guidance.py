"""Closed-loop guidance in simulation: a simulated walker follows the guidance of the previous frame
(`sim` sensor, `walker: follow-guidance`) through dense odometry, Manhattan floor, free space and
floorplan wayfinding to a destination; success = arrived within 0.5 m with no collision (the true
position within 0.2 m of an obstacle or wall). With --drift, the odometry gets 3 % scale error and
2 deg yaw per 10 m (`pose-drift`), run with and without wall matching, on the first --drift-seeds
seeds; the drift figure is the position error at arrival: |guidance's estimated position on the
floorplan − the true position| at the last frame (m).

Bars (issue 10): ≥ 9/10 runs per scene succeed; zero collisions; with drift, the position error at
arrival ≤ 0.3 m with wall matching (the error without matching is reported beside it).
The JSON line: success_rate, collisions, arrival_error_m (median position error at arrival with
drift and wall matching; without --drift: without drift), arrival_error_no_reset_m (with drift,
without matching), per_scene (arrived / collisions / successes per scene), cpu_s_per_frame.

    .venv/bin/python benchmarks/guidance.py [--seeds 10] [--seed 0] [--scenes office,corridor] [--drift] [--drift-seeds 3] [--json]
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


def closed_loop(scene: str, seed: int, folder: Path, drift: bool = False, wall_matching: bool = True, width: int = 640) -> dict:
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
    t0, c0 = time.perf_counter(), time.process_time()
    result = run_profile(profile, out_dir=out)
    wall_s, cpu_s = time.perf_counter() - t0, time.process_time() - c0
    _, gt = read_trajectory(out / "groundtruth.tum")
    true_end = gt[-1][:2, 3]
    error = float(np.linalg.norm(true_end - goal))
    guidance = result.report["plugins"]["guidance"]
    metrics = result.report["plugins"]["truth-metrics"]["metrics"]
    arrived = bool(guidance.get("arrived"))
    collisions = int(metrics.get("collisions", 0))
    estimate = guidance.get("position_plan")
    frames = max(1, result.report["frames"])
    return {
        "scene": scene, "seed": seed, "arrived": arrived, "goal_error_m": error,
        "position_error_m": None if estimate is None else float(np.linalg.norm(np.asarray(estimate) - true_end)),
        "collisions": collisions, "clearance_min_m": metrics.get("clearance_min_m"),
        "success": arrived and error <= 0.5 and collisions == 0,
        "frames": result.report["frames"], "ms_per_frame": 1e3 * wall_s / frames, "cpu_ms_per_frame": 1e3 * cpu_s / frames,
        "wall_corrections": guidance.get("wall_corrections"), "frame_held_frames": guidance.get("frame_held_frames"),
    }


def _line(r: dict) -> str:
    return (f"{'OK  ' if r['success'] else 'FAIL'} arrived={r['arrived']!s:<5} goal error {r['goal_error_m']:.2f} m, position error {r['position_error_m']:.2f} m, "
            f"collisions {r['collisions']}, clearance {r['clearance_min_m']:.2f} m, {r['frames']} frames, "
            f"{r['cpu_ms_per_frame']:.0f} ms CPU/frame ({r['ms_per_frame']:.0f} wall), frame held {r['frame_held_frames']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10, help="runs per scene")
    ap.add_argument("--seed", type=int, default=0, help="first seed")
    ap.add_argument("--scenes", default="office,corridor", help="comma-separated sim scenes")
    ap.add_argument("--drift", action="store_true", help="also run with injected odometry drift, with and without wall matching")
    ap.add_argument("--drift-seeds", type=int, default=3, help="with --drift: drifted runs on the first N seeds of each scene")
    ap.add_argument("--no-bar-runs", action="store_true", help="with --drift: only the drifted runs")
    ap.add_argument("--width", type=int, default=640, help="sim image width (px; the Xtion's 640: at 320 manhattan-floor finds no floor and loses the yaw)")
    ap.add_argument("--json", action="store_true", help="print a JSON line last")
    args = ap.parse_args()
    scenes = args.scenes.split(",")
    runs, drift_runs = [], []
    with tempfile.TemporaryDirectory(prefix="navaid-guidance-") as tmp:
        folder = Path(tmp)
        for scene in scenes:
            for seed in range(args.seed, args.seed + args.seeds):
                if not args.no_bar_runs:
                    r = closed_loop(scene, seed, folder, width=args.width)
                    runs.append(r)
                    print(f"{scene:<9} seed {seed:>3}: {_line(r)}", flush=True)
                if args.drift and seed < args.seed + args.drift_seeds:
                    with_reset = closed_loop(scene, seed, folder, drift=True, wall_matching=True, width=args.width)
                    without = closed_loop(scene, seed, folder, drift=True, wall_matching=False, width=args.width)
                    drift_runs.append((with_reset, without))
                    print(f"{scene:<9} seed {seed:>3} drift, wall matching: {_line(with_reset)}", flush=True)
                    print(f"{scene:<9} seed {seed:>3} drift, no matching:   {_line(without)}", flush=True)
    summary: dict = {"success_rate": None, "collisions": None, "arrival_error_m": None, "arrival_error_no_reset_m": None}
    if runs:
        summary["success_rate"] = sum(r["success"] for r in runs) / len(runs)
        summary["collisions"] = sum(r["collisions"] for r in runs)
        summary["arrival_error_m"] = statistics.median(r["position_error_m"] for r in runs)
        summary["goal_error_m"] = statistics.median(r["goal_error_m"] for r in runs)
        summary["per_scene"] = {
            s: {k: sum(int(r[k] if k != "collisions" else r[k] > 0) for r in runs if r["scene"] == s) for k in ("arrived", "collisions", "success")}
            | {"runs": sum(r["scene"] == s for r in runs)}
            for s in scenes
        }
        summary["cpu_ms_per_frame"] = statistics.median(r["cpu_ms_per_frame"] for r in runs)
        print("\nscene      runs  arrived  runs with collisions  successes   (bar: successes >= 9/10, no collisions)")
        for s, v in summary["per_scene"].items():
            print(f"{s:<10} {v['runs']:>4}  {v['arrived']:>7}  {v['collisions']:>20}  {v['success']:>9}")
        print(f"success rate {summary['success_rate']:.2f}, collisions {summary['collisions']} frames, goal error median {summary['goal_error_m']:.2f} m, "
              f"position error at arrival median {summary['arrival_error_m']:.2f} m, {summary['cpu_ms_per_frame']:.0f} ms CPU/frame")
    if drift_runs:
        summary["arrival_error_m"] = statistics.median(a["position_error_m"] for a, _ in drift_runs)
        summary["arrival_error_no_reset_m"] = statistics.median(b["position_error_m"] for _, b in drift_runs)
        summary["arrival_error_drift_max_m"] = max(a["position_error_m"] for a, _ in drift_runs)
        summary["arrival_error_no_reset_max_m"] = max(b["position_error_m"] for _, b in drift_runs)
        print(f"with drift (3 %, 2 deg/10 m), {len(drift_runs)} runs: position error at arrival median {summary['arrival_error_m']:.2f} m "
              f"(max {summary['arrival_error_drift_max_m']:.2f}) with wall matching, {summary['arrival_error_no_reset_m']:.2f} m "
              f"(max {summary['arrival_error_no_reset_max_m']:.2f}) without   (bar: <= 0.3 m with matching)")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
