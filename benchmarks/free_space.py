"""Benchmark of ``manhattan-floor`` + ``free-space`` on every built-in ``sim`` scene.

For each scene the ``sim`` sensor (rgbd, 640×480, Kinect-like depth 0.5–4.5 m) walks its
``straight`` path (``--trajectory`` to change) for ``--frames`` frames; ``manhattan-floor`` runs
without a pose (every frame estimated from that frame alone, the previous one only labelling the
axes) and two ``free-space`` instances run on its output:

* the default one (rays to 10 m, as the paper and the sim's truth contract), scored against the
  contract's ``free_space_abs`` → ``iou_median``, ``unsafe_p99``;
* one whose rays stop at the sensor's depth range (``max_range_m`` = 4.5 m), scored against the
  sim's ``free_space_sensed_abs`` (the visibility region cut at the sensor's 4.5 m range) →
  ``iou_median_sensed``, ``unsafe_p99_sensed`` (what a 4.5 m depth camera can know; the figures
  the bars are checked on).

IoU and unsafe fraction are exact polygon intersections (shapely, as the ``truth-metrics`` output).

The polygons are compared in the sim's world frame: polygon_camera mapped through the true
T_world_camera, so the pose of the absolute frame does not enter the free-space figures.
``floor_err_deg`` / ``manhattan_err_deg`` are medians (``..._p99`` the 99th percentiles) of the
floor-normal error and of the rotation error of world_from_camera (strict: axis labels count).

Timing: ``ms_per_frame_median`` = manhattan-floor + default free-space per frame in that run
(no pose: lines every frame). ``ms_per_frame_median_with_pose`` reruns the pair with a ``pose``
field (taken from the sim's ground truth, standing in for the odometry; timing only) so that
manhattan-floor carries the orientation and re-runs LSD every ``lines_every`` frames as in the
helmet profile. The machine is shared: both are medians measured in the same process, as wall
time and as this process's CPU time (``cpu_ms_...``, which other processes' load inflates less);
the 1-minute load average is reported with them. ``manhattan_floor_cpu_ms_median`` (``..._with_pose``)
is manhattan-floor's own share (CPU).

The last table ("bars") checks issue 4's bars per scene: sensed IoU median ≥ 0.90, unsafe
fraction ≤ 1 % in 99 % of frames (p99), floor-normal and Manhattan errors ≤ 2° (p99 over the
frames, stricter than a median), and the ms/frame median ≤ 15 (wall and CPU, with and without a
pose); ``--json`` adds them under ``bars``.

Usage: ``.venv/bin/python benchmarks/free_space.py [--seed N] [--frames N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from navaid import State  # noqa: E402
from navaid.metrics.polygon import manhattan_error_deg, plane_normal_error_deg, polygon_camera_to_world  # noqa: E402
from navaid_plugins.free_space import FreeSpacePlugin  # noqa: E402
from navaid_plugins.manhattan_floor import ManhattanFloor  # noqa: E402
from navaid_plugins.sim import SimSensor  # noqa: E402
from navaid_plugins.sim.builtin import BUILTIN_SCENES  # noqa: E402
from navaid_plugins.truth_metrics import iou_and_unsafe_fraction  # noqa: E402

SENSED_RANGE_M = 4.5


def _apply(plugin, state: State) -> np.ndarray:
    """Run one plugin on ``state``; (wall ms, process CPU ms)."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = plugin.process(state) or {}
    ms = np.array([(time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3])
    for k, v in out.items():
        state.set(k, v)
    return ms


def run_scene(scene: str, seed: int, frames: int, trajectory: str) -> dict:
    sensor = SimSensor(SimSensor.Config(scene=scene, seed=seed, trajectory=trajectory, frames=frames, depth_max=SENSED_RANGE_M))
    sensor.open()
    mf = ManhattanFloor()
    fs = FreeSpacePlugin()
    fs_sensed = FreeSpacePlugin(FreeSpacePlugin.Config(max_range_m=SENSED_RANGE_M))
    mf_pose, fs_pose = ManhattanFloor(), FreeSpacePlugin()
    iou, unsafe, iou_s, unsafe_s, floor_err, manh_err, ms, ms_pose, mf_ms, mf_ms_pose = ([] for _ in range(10))
    T0 = None
    try:
        while (frame := sensor.read()) is not None:
            truth = frame.truth
            T = np.asarray(truth["world_from_camera"])
            state = State(frame)
            t = _apply(mf, state)
            if state.floor is None:  # no floor: nothing to score (counted as a failure below)
                floor_err.append(180.0)
                manh_err.append(manhattan_error_deg(state.world_from_camera, T))
                iou.append(0.0)
                iou_s.append(0.0)
                unsafe.append(0.0)
                unsafe_s.append(0.0)
                continue
            mf_ms.append(t.copy())
            t += _apply(fs, state)
            ms.append(t)
            poly = polygon_camera_to_world(state.free_space.polygon_camera, T)
            scores = iou_and_unsafe_fraction(poly, np.asarray(truth["free_space_abs"]))
            iou.append(scores[0])
            unsafe.append(scores[1])
            sensed = State(frame)
            sensed.set("floor", state.floor)
            sensed.set("world_from_camera", state.world_from_camera)
            _apply(fs_sensed, sensed)
            poly_s = polygon_camera_to_world(sensed.free_space.polygon_camera, T)
            scores = iou_and_unsafe_fraction(poly_s, np.asarray(truth["free_space_sensed_abs"]))
            iou_s.append(scores[0])
            unsafe_s.append(scores[1])
            floor_err.append(plane_normal_error_deg(state.floor.plane_camera, truth["floor_plane_camera"]))
            manh_err.append(manhattan_error_deg(state.world_from_camera, T))
            # timing with a pose (ground truth standing in for odometry)
            T0 = T if T0 is None else T0
            posed = State(frame)
            posed.set("pose", np.linalg.inv(T0) @ T)
            t = _apply(mf_pose, posed)
            mf_ms_pose.append(t.copy())
            if posed.floor is not None:
                t += _apply(fs_pose, posed)
                ms_pose.append(t)
    finally:
        sensor.close()

    def p99(x):
        return float(np.percentile(x, 99)) if x else float("nan")

    return {
        "frames": len(iou),
        "iou_median": float(np.median(iou)),
        "unsafe_p99": p99(unsafe),
        "iou_median_sensed": float(np.median(iou_s)),
        "unsafe_p99_sensed": p99(unsafe_s),
        "floor_err_deg": float(np.median(floor_err)),
        "floor_err_p99_deg": p99(floor_err),
        "manhattan_err_deg": float(np.median(manh_err)),
        "manhattan_err_p99_deg": p99(manh_err),
        "ms": [m[0] for m in ms],
        "ms_pose": [m[0] for m in ms_pose],
        "cpu_ms": [m[1] for m in ms],
        "cpu_ms_pose": [m[1] for m in ms_pose],
        "mf_cpu_ms": [m[1] for m in mf_ms],
        "mf_cpu_ms_pose": [m[1] for m in mf_ms_pose],
    }


BAR_IOU, BAR_UNSAFE, BAR_DEG, BAR_MS = 0.90, 0.01, 2.0, 15.0


def _median(x: list[float]) -> float:
    return statistics.median(x) if x else float("nan")


def scene_bars(r: dict) -> dict[str, bool]:
    """Issue 4's per-scene bars on the sensed figures (errors as p99 over the frames)."""
    return {
        "iou": bool(r["iou_median_sensed"] >= BAR_IOU),
        "unsafe": bool(r["unsafe_p99_sensed"] <= BAR_UNSAFE),
        "floor": bool(r["floor_err_p99_deg"] <= BAR_DEG),
        "manhattan": bool(r["manhattan_err_p99_deg"] <= BAR_DEG),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0, help="sim seed: new random variants of every scene")
    ap.add_argument("--frames", type=int, default=60, help="frames per scene")
    ap.add_argument("--trajectory", default="straight", choices=["straight", "turn", "loop", "look-around"])
    ap.add_argument("--scenes", nargs="*", default=list(BUILTIN_SCENES), help="scenes to run")
    ap.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    args = ap.parse_args(argv)

    scenes, timing = {}, {"ms": [], "ms_pose": [], "cpu_ms": [], "cpu_ms_pose": [], "mf_cpu_ms": [], "mf_cpu_ms_pose": []}
    print(f"seed {args.seed}, {args.frames} frames per scene, trajectory {args.trajectory}")
    print(f"{'scene':12s} {'n':>4s} {'IoU':>6s} {'unsafe99':>8s} {'IoU4.5':>7s} {'uns4.5':>7s} {'floor°':>7s} "
          f"{'fl99°':>6s} {'manh°':>6s} {'mh99°':>6s} {'ms':>6s} {'cpu':>5s} {'ms(pose)':>8s} {'cpu(pose)':>9s} {'mf cpu':>6s} "
          f"{'mf(pose)':>8s}")
    for name in args.scenes:
        r = run_scene(name, args.seed, args.frames, args.trajectory)
        for key in timing:
            timing[key] += r[key]
        medians = {key: _median(r.pop(key)) for key in list(timing)}
        r["ms_per_frame_median"], r["ms_per_frame_median_with_pose"] = medians["ms"], medians["ms_pose"]
        r["cpu_ms_per_frame_median"], r["cpu_ms_per_frame_median_with_pose"] = medians["cpu_ms"], medians["cpu_ms_pose"]
        r["manhattan_floor_cpu_ms_median"] = medians["mf_cpu_ms"]
        r["manhattan_floor_cpu_ms_median_with_pose"] = medians["mf_cpu_ms_pose"]
        r["bars"] = scene_bars(r)
        scenes[name] = r
        print(
            f"{name:12s} {r['frames']:4d} {r['iou_median']:6.3f} {r['unsafe_p99']:8.3f} {r['iou_median_sensed']:7.3f} "
            f"{r['unsafe_p99_sensed']:7.3f} {r['floor_err_deg']:7.2f} {r['floor_err_p99_deg']:6.2f} "
            f"{r['manhattan_err_deg']:6.2f} {r['manhattan_err_p99_deg']:6.2f} {medians['ms']:6.1f} "
            f"{medians['cpu_ms']:5.1f} {medians['ms_pose']:8.1f} {medians['cpu_ms_pose']:9.1f} {medians['mf_cpu_ms']:6.1f} "
            f"{medians['mf_cpu_ms_pose']:8.1f}"
        )
    summary = {
        "scenes": scenes,
        "ms_per_frame_median": _median(timing["ms"]),
        "ms_per_frame_median_with_pose": _median(timing["ms_pose"]),
        "cpu_ms_per_frame_median": _median(timing["cpu_ms"]),
        "cpu_ms_per_frame_median_with_pose": _median(timing["cpu_ms_pose"]),
        "manhattan_floor_cpu_ms_median": _median(timing["mf_cpu_ms"]),
        "manhattan_floor_cpu_ms_median_with_pose": _median(timing["mf_cpu_ms_pose"]),
        "load_average_1min": os.getloadavg()[0],
        "seed": args.seed,
        "frames_per_scene": args.frames,
        "trajectory": args.trajectory,
    }
    timing_bars = {
        key: bool(summary[key] <= BAR_MS)
        for key in ("ms_per_frame_median", "ms_per_frame_median_with_pose", "cpu_ms_per_frame_median",
                    "cpu_ms_per_frame_median_with_pose")
    }
    summary["bars"] = {"scenes": {n: r["bars"] for n, r in scenes.items()}, "timing": timing_bars}

    def mark(ok: bool) -> str:
        return "met" if ok else "MISSED"

    print(f"\nbars (sensed free space; errors p99 over frames): IoU median ≥ {BAR_IOU}, unsafe p99 ≤ "
          f"{BAR_UNSAFE:.0%}, floor and Manhattan ≤ {BAR_DEG}°")
    print(f"{'scene':12s} {'IoU4.5':>7s} {'':6s} {'uns99':>6s} {'':6s} {'fl99°':>6s} {'':6s} {'mh99°':>6s}")
    for n, r in scenes.items():
        b = r["bars"]
        print(f"{n:12s} {r['iou_median_sensed']:7.3f} {mark(b['iou']):6s} {r['unsafe_p99_sensed']:6.3f} "
              f"{mark(b['unsafe']):6s} {r['floor_err_p99_deg']:6.2f} {mark(b['floor']):6s} "
              f"{r['manhattan_err_p99_deg']:6.2f} {mark(b['manhattan'])}")
    print(f"manhattan-floor + free-space, median over all scenes (bar ≤ {BAR_MS:.0f} ms): no pose "
          f"{summary['ms_per_frame_median']:.1f} ms wall / {summary['cpu_ms_per_frame_median']:.1f} ms CPU; with a pose "
          f"{summary['ms_per_frame_median_with_pose']:.1f} ms wall / {summary['cpu_ms_per_frame_median_with_pose']:.1f} ms CPU; "
          f"load average {summary['load_average_1min']:.1f}")
    print(f"manhattan-floor alone, CPU median: no pose {summary['manhattan_floor_cpu_ms_median']:.1f} ms, with a pose "
          f"{summary['manhattan_floor_cpu_ms_median_with_pose']:.1f} ms")
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
