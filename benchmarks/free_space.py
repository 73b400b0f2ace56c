"""Benchmark of ``manhattan-floor`` + ``free-space`` on every built-in ``sim`` scene.

For each scene the ``sim`` sensor (rgbd, 640×480, Kinect-like depth 0.5–4.5 m) walks its
``straight`` path (``--trajectory`` to change) for ``--frames`` frames; ``manhattan-floor`` runs
without a pose (every frame estimated from that frame alone, the previous one only labelling the
axes) and two ``free-space`` instances run on its output:

* the default one (rays to 10 m, as the paper and the sim's truth contract), scored against the
  contract's ``free_space_abs`` → ``iou_median``, ``unsafe_p99``;
* one whose rays stop at the sensor's depth range (``max_range_m`` = 4.5 m), scored against the
  truth polygon clipped to the disc of the same radius about the camera's floor point →
  ``iou_median_sensed``, ``unsafe_p99_sensed`` (what a 4.5 m depth camera can know).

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
the 1-minute load average is reported with them.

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
from navaid.metrics.polygon import (  # noqa: E402
    manhattan_error_deg,
    plane_normal_error_deg,
    polygon_camera_to_world,
    polygon_iou,
    unsafe_area,
)
from navaid_plugins.free_space import FreeSpacePlugin  # noqa: E402
from navaid_plugins.manhattan_floor import ManhattanFloor  # noqa: E402
from navaid_plugins.sim import SimSensor  # noqa: E402
from navaid_plugins.sim.builtin import BUILTIN_SCENES  # noqa: E402

SENSED_RANGE_M = 4.5


def _disc(center: np.ndarray, radius: float, n: int = 720) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return center + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def _clip_to_disc(poly: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """The truth polygon ∩ disc, as a polygon (test-side helper; shapely is fine here)."""
    import shapely.geometry as sg

    shape = sg.Polygon(poly).intersection(sg.Polygon(_disc(center, radius)))
    if shape.is_empty:
        return np.zeros((0, 2))
    if shape.geom_type != "Polygon":
        shape = max(shape.geoms, key=lambda g: g.area)
    return np.asarray(shape.exterior.coords)[:-1]


def _apply(plugin, state: State) -> np.ndarray:
    """Run one plugin on ``state``; (wall ms, process CPU ms)."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = plugin.process(state) or {}
    ms = np.array([(time.perf_counter() - t0) * 1e3, (time.process_time() - c0) * 1e3])
    for k, v in out.items():
        state.set(k, v)
    return ms


def run_scene(scene: str, seed: int, frames: int, trajectory: str) -> dict:
    sensor = SimSensor(SimSensor.Config(scene=scene, seed=seed, trajectory=trajectory, frames=frames))
    sensor.open()
    mf = ManhattanFloor()
    fs = FreeSpacePlugin()
    fs_sensed = FreeSpacePlugin(FreeSpacePlugin.Config(max_range_m=SENSED_RANGE_M))
    mf_pose, fs_pose = ManhattanFloor(), FreeSpacePlugin()
    iou, unsafe, iou_s, unsafe_s, floor_err, manh_err, ms, ms_pose = ([] for _ in range(8))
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
            t += _apply(fs, state)
            ms.append(t)
            poly = polygon_camera_to_world(state.free_space.polygon_camera, T)
            iou.append(polygon_iou(poly, truth["free_space_abs"], 2000))
            unsafe.append(unsafe_area(poly, truth["free_space_abs"], 2000)[1])
            sensed = State(frame)
            sensed.set("floor", state.floor)
            sensed.set("world_from_camera", state.world_from_camera)
            _apply(fs_sensed, sensed)
            truth_s = _clip_to_disc(np.asarray(truth["free_space_abs"]), T[:2, 3], SENSED_RANGE_M)
            poly_s = polygon_camera_to_world(sensed.free_space.polygon_camera, T)
            iou_s.append(polygon_iou(poly_s, truth_s, 2000))
            unsafe_s.append(unsafe_area(poly_s, truth_s, 2000)[1])
            floor_err.append(plane_normal_error_deg(state.floor.plane_camera, truth["floor_plane_camera"]))
            manh_err.append(manhattan_error_deg(state.world_from_camera, T))
            # timing with a pose (ground truth standing in for odometry)
            T0 = T if T0 is None else T0
            posed = State(frame)
            posed.set("pose", np.linalg.inv(T0) @ T)
            t = _apply(mf_pose, posed)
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
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0, help="sim seed: new random variants of every scene")
    ap.add_argument("--frames", type=int, default=60, help="frames per scene")
    ap.add_argument("--trajectory", default="straight", choices=["straight", "turn", "loop", "look-around"])
    ap.add_argument("--scenes", nargs="*", default=list(BUILTIN_SCENES), help="scenes to run")
    ap.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    args = ap.parse_args(argv)

    scenes, all_ms, all_ms_pose, all_cpu, all_cpu_pose = {}, [], [], [], []
    header = f"{'scene':12s} {'n':>4s} {'IoU':>6s} {'unsafe99':>8s} {'IoU4.5':>7s} {'uns4.5':>7s} {'floor°':>7s} {'fl99°':>6s} {'manh°':>6s} {'mh99°':>6s} {'ms':>6s} {'ms(pose)':>8s}"
    print(f"seed {args.seed}, {args.frames} frames per scene, trajectory {args.trajectory}")
    print(header)
    for name in args.scenes:
        r = run_scene(name, args.seed, args.frames, args.trajectory)
        all_ms += r["ms"]
        all_ms_pose += r["ms_pose"]
        all_cpu += r.pop("cpu_ms")
        all_cpu_pose += r.pop("cpu_ms_pose")
        msm = statistics.median(r.pop("ms")) if r["frames"] else float("nan")
        msp = statistics.median(r["ms_pose"]) if r["ms_pose"] else float("nan")
        r.pop("ms_pose")
        r["ms_per_frame_median"], r["ms_per_frame_median_with_pose"] = msm, msp
        scenes[name] = r
        print(
            f"{name:12s} {r['frames']:4d} {r['iou_median']:6.3f} {r['unsafe_p99']:8.3f} {r['iou_median_sensed']:7.3f} "
            f"{r['unsafe_p99_sensed']:7.3f} {r['floor_err_deg']:7.2f} {r['floor_err_p99_deg']:6.2f} "
            f"{r['manhattan_err_deg']:6.2f} {r['manhattan_err_p99_deg']:6.2f} {msm:6.1f} {msp:8.1f}"
        )
    summary = {
        "scenes": scenes,
        "ms_per_frame_median": statistics.median(all_ms) if all_ms else None,
        "ms_per_frame_median_with_pose": statistics.median(all_ms_pose) if all_ms_pose else None,
        "cpu_ms_per_frame_median": statistics.median(all_cpu) if all_cpu else None,
        "cpu_ms_per_frame_median_with_pose": statistics.median(all_cpu_pose) if all_cpu_pose else None,
        "load_average_1min": os.getloadavg()[0],
        "seed": args.seed,
        "frames_per_scene": args.frames,
        "trajectory": args.trajectory,
    }
    print(f"all scenes: {summary['ms_per_frame_median']:.1f} ms/frame median (no pose), "
          f"{summary['ms_per_frame_median_with_pose']:.1f} ms/frame with a pose (wall); CPU "
          f"{summary['cpu_ms_per_frame_median']:.1f} / {summary['cpu_ms_per_frame_median_with_pose']:.1f} ms; "
          f"load average {summary['load_average_1min']:.1f}")
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
