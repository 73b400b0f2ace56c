"""Benchmark of ``manhattan-floor`` + ``free-space`` on every built-in ``sim`` scene.

For each scene the ``sim`` sensor (rgbd, 640×480, Kinect-like depth 0.5–4.5 m) walks its
``straight`` path (``--trajectory`` to change) for ``--frames`` frames (0: the whole walk). Two
pairs of the plugins run on the same frames:

* **with a pose** (the helmet profile's configuration, the figures the bars are checked on):
  ``dense-odometry`` runs on the frames and its ``pose`` goes to ``manhattan-floor`` (which carries
  the Manhattan frame and the floor between re-estimations) and to ``free-space`` (whose
  blind-zone memory keeps the obstacles that went under the image's bottom edge);
  ``--pose truth`` gives them the sim's true motion instead (to tell perception errors from
  odometry errors);
* **without a pose** (``single_frame`` in the JSON): every frame alone, the paper's per-frame
  polygon. A head camera 1.65 m up pitched 15° down sees the floor only from ~2 m on, so a low
  box or a stair edge the user walks up to is inside this polygon in the last frames before it.

Each pair has two ``free-space`` instances:

* the default one (rays to 10 m, as the paper and the sim's truth contract), scored against the
  contract's ``free_space_abs`` → ``iou_median``, ``unsafe_p99``;
* one whose polygon stops where the floor lies deeper than the sensor's depth range
  (``sensed_depth_m`` = 4.5 m along the optical axis: a line across the view, ~4.2 m ahead of a
  1.65 m camera pitched 15° down), scored against the sim's ``free_space_sensed_abs`` (the
  visibility region cut at the same floor line) →
  ``iou_median_sensed``, ``unsafe_p99_sensed`` (what a 4.5 m depth camera can know; the figures
  the bars are checked on), ``unsafe_frames_over_1pct_sensed``.

IoU and unsafe fraction are exact polygon intersections (shapely, as the ``truth-metrics`` output).

The polygons are compared in the sim's world frame: polygon_camera mapped through the true
T_world_camera, so the pose of the absolute frame does not enter the free-space figures.
``floor_err_deg`` / ``manhattan_err_deg`` are medians (``..._p99`` the 99th percentiles) of the
floor-normal error and of the rotation error of world_from_camera (strict: axis labels count);
``floor_height_err_p99_m`` the 99th percentile of the error of the camera's height above the
floor (the plane's d, m; no bar: the issue scores the normal, but a floor taken at the bottom of
a stairwell has the right normal).

Timing: ``ms_per_frame_median`` = manhattan-floor + default free-space per frame without a pose
(lines every frame), ``ms_per_frame_median_with_pose`` with one (manhattan-floor carries the
orientation and re-runs LSD every ``lines_every`` frames as in the helmet profile); the
odometry's own time is not counted. The machine is shared: both are medians measured in the same
process, as wall time and as this process's CPU time (``cpu_ms_...``, which other processes' load
inflates less); the 1-minute load average is reported with them.
``manhattan_floor_cpu_ms_median`` (``..._with_pose``) is manhattan-floor's own share (CPU).

The "bars" tables check issue 4's bars per scene, for both pairs: sensed IoU median ≥ 0.90,
unsafe fraction ≤ 1 % in 99 % of frames (p99), floor-normal and Manhattan errors ≤ 2° (p99 over
the frames, stricter than a median), and the ms/frame median ≤ 15 (wall and CPU, with and
without a pose); ``--json`` adds them under ``bars`` (the pair without a pose under
``single_frame.bars``).

Usage: ``.venv/bin/python benchmarks/free_space.py [--seed N] [--frames N] [--trajectory T] [--scenes ...]
[--pose odometry|truth] [--free-space KEY=VALUE ...] [--json]``.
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
import yaml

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


class _Pair:
    """One ``manhattan-floor`` and two ``free-space`` instances (rays to 10 m; rays cut at the
    sensed range) on the frames of one scene, with their scores and timings."""

    def __init__(self, free_space: dict | None = None):
        self.mf = ManhattanFloor()
        self.fs = FreeSpacePlugin(FreeSpacePlugin.Config(**(free_space or {})))
        self.fs_sensed = FreeSpacePlugin(FreeSpacePlugin.Config(**{**(free_space or {}), "sensed_depth_m": SENSED_RANGE_M}))
        for plugin in (self.mf, self.fs, self.fs_sensed):
            plugin.open()
        self.scores = {key: [] for key in ("iou", "unsafe", "iou_s", "unsafe_s", "floor_err", "floor_height_err", "manh_err")}
        self.ms, self.mf_ms = [], []

    def step(self, frame, odometry: dict) -> None:
        """Run the pair on ``frame`` with the odometry's fields (``pose``, ``tracking``; none
        for the pair without a pose) and score it."""
        truth = frame.truth
        T = np.asarray(truth["world_from_camera"])
        state = State(frame)
        for key, value in odometry.items():
            state.set(key, value)
        t = _apply(self.mf, state)
        sc = self.scores
        sc["manh_err"].append(manhattan_error_deg(state.world_from_camera, T))
        if state.floor is None:  # no floor: nothing to score, counted as a failure
            for key in ("iou", "iou_s", "unsafe", "unsafe_s"):
                sc[key].append(0.0)
            sc["floor_err"].append(180.0)
            return
        self.mf_ms.append(t.copy())
        sensed = State(frame)
        for key in ("pose", "tracking", "floor", "world_from_camera"):
            if state.get(key) is not None:
                sensed.set(key, state.get(key))
        t += _apply(self.fs, state)
        self.ms.append(t)
        _apply(self.fs_sensed, sensed)
        for poly_cam, true_abs, iou_key, unsafe_key in (
            (state.free_space.polygon_camera, truth["free_space_abs"], "iou", "unsafe"),
            (sensed.free_space.polygon_camera, truth["free_space_sensed_abs"], "iou_s", "unsafe_s"),
        ):
            iou, unsafe = iou_and_unsafe_fraction(polygon_camera_to_world(poly_cam, T), np.asarray(true_abs))
            sc[iou_key].append(iou)
            sc[unsafe_key].append(unsafe)
        sc["floor_err"].append(plane_normal_error_deg(state.floor.plane_camera, truth["floor_plane_camera"]))
        sc["floor_height_err"].append(abs(float(state.floor.plane_camera[3]) - float(truth["floor_plane_camera"][3])))

    def close(self) -> None:
        for plugin in (self.mf, self.fs, self.fs_sensed):
            plugin.close()

    def figures(self) -> dict:
        def p99(x):
            return float(np.percentile(x, 99)) if x else float("nan")

        sc = self.scores
        return {
            "frames": len(sc["iou"]),
            "iou_median": float(np.median(sc["iou"])),
            "unsafe_p99": p99(sc["unsafe"]),
            "iou_median_sensed": float(np.median(sc["iou_s"])),
            "unsafe_p99_sensed": p99(sc["unsafe_s"]),
            "unsafe_frames_over_1pct_sensed": int(np.sum(np.asarray(sc["unsafe_s"]) > 0.01)),
            "floor_err_deg": float(np.median(sc["floor_err"])),
            "floor_err_p99_deg": p99(sc["floor_err"]),
            "floor_height_err_p99_m": p99(sc["floor_height_err"]),
            "manhattan_err_deg": float(np.median(sc["manh_err"])),
            "manhattan_err_p99_deg": p99(sc["manh_err"]),
        }


def _odometry():
    """The helmet profile's estimator (``dense-odometry``), opened."""
    from navaid_plugins.dense_odometry import DenseOdometry

    odometry = DenseOdometry()
    odometry.open()
    return odometry


def run_scene(scene: str, seed: int, frames: int, trajectory: str, pose_source: str, free_space: dict | None = None) -> dict:
    """Both pairs on one scene's walk: ``single`` without a pose (the paper's per-frame figures)
    and ``posed`` with the ``pose`` of ``pose_source`` (``odometry``: dense-odometry run on the
    frames, as the helmet profile; ``truth``: the sim's true motion, for diagnosis);
    ``free_space``: config fields for every free-space instance."""
    sensor = SimSensor(SimSensor.Config(scene=scene, seed=seed, trajectory=trajectory, frames=frames, depth_max=SENSED_RANGE_M))
    sensor.open()
    single, posed = _Pair(free_space), _Pair(free_space)
    odometry = _odometry() if pose_source == "odometry" else None
    T0 = None
    try:
        while (frame := sensor.read()) is not None:
            single.step(frame, {})
            if odometry is not None:
                out = odometry.process(State(frame))
                fields = {"pose": out["pose"], "tracking": out["tracking"]}
            else:
                T = np.asarray(frame.truth["world_from_camera"])
                T0 = T if T0 is None else T0
                fields = {"pose": np.linalg.inv(T0) @ T}
            posed.step(frame, fields)
    finally:
        sensor.close()
        for pair in (single, posed):
            pair.close()
        if odometry is not None:
            odometry.close()
    result = posed.figures()
    result["single_frame"] = single.figures()
    result.update({
        "ms": [m[0] for m in single.ms],
        "ms_pose": [m[0] for m in posed.ms],
        "cpu_ms": [m[1] for m in single.ms],
        "cpu_ms_pose": [m[1] for m in posed.ms],
        "mf_cpu_ms": [m[1] for m in single.mf_ms],
        "mf_cpu_ms_pose": [m[1] for m in posed.mf_ms],
    })
    return result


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


def _row(name: str, r: dict) -> str:
    return (f"{name:12s} {r['frames']:4d} {r['iou_median']:6.3f} {r['unsafe_p99']:8.3f} {r['iou_median_sensed']:7.3f} "
            f"{r['unsafe_p99_sensed']:7.3f} {r['unsafe_frames_over_1pct_sensed']:5d} {r['floor_err_deg']:7.2f} "
            f"{r['floor_err_p99_deg']:6.2f} {r['manhattan_err_deg']:6.2f} {r['manhattan_err_p99_deg']:6.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0, help="sim seed: new random variants of every scene")
    ap.add_argument("--frames", type=int, default=60, help="frames per scene (0: the whole walk)")
    ap.add_argument("--trajectory", default="straight", choices=["straight", "turn", "loop", "look-around"])
    ap.add_argument("--scenes", nargs="*", default=list(BUILTIN_SCENES), help="scenes to run")
    ap.add_argument("--pose", default="odometry", choices=["odometry", "truth"],
                    help="the pose of the posed pair: dense-odometry on the frames (the helmet profile) or the sim's true motion")
    ap.add_argument("--free-space", action="append", default=[], metavar="KEY=VALUE",
                    help="set a free-space config field (YAML value) for every instance, e.g. box_margin_m=0.02; repeatable")
    ap.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    args = ap.parse_args(argv)
    free_space = {}
    for item in args.free_space:
        key, sep, value = item.partition("=")
        if not sep or key not in FreeSpacePlugin.Config.model_fields:
            ap.error(f"--free-space {item!r}: expected KEY=VALUE with KEY one of {', '.join(FreeSpacePlugin.Config.model_fields)}")
        free_space[key] = yaml.safe_load(value)

    scenes, timing = {}, {"ms": [], "ms_pose": [], "cpu_ms": [], "cpu_ms_pose": [], "mf_cpu_ms": [], "mf_cpu_ms_pose": []}
    print(f"seed {args.seed}, {args.frames or 'all'} frames per scene, trajectory {args.trajectory}, pose from {args.pose}"
          + (f", free-space {free_space}" if free_space else ""))
    header = (f"{'scene':12s} {'n':>4s} {'IoU':>6s} {'unsafe99':>8s} {'IoU4.5':>7s} {'uns4.5':>7s} {'n>1%':>5s} {'floor°':>7s} "
              f"{'fl99°':>6s} {'manh°':>6s} {'mh99°':>6s}")
    timing_header = f"{'scene':12s} {'ms':>6s} {'cpu':>5s} {'ms(pose)':>8s} {'cpu(pose)':>9s} {'mf cpu':>6s} {'mf(pose)':>8s}"
    rows_posed, rows_single, rows_timing = [], [], []
    for name in args.scenes:
        r = run_scene(name, args.seed, args.frames or None, args.trajectory, args.pose, free_space)
        for key in timing:
            timing[key] += r[key]
        medians = {key: _median(r.pop(key)) for key in list(timing)}
        r["ms_per_frame_median"], r["ms_per_frame_median_with_pose"] = medians["ms"], medians["ms_pose"]
        r["cpu_ms_per_frame_median"], r["cpu_ms_per_frame_median_with_pose"] = medians["cpu_ms"], medians["cpu_ms_pose"]
        r["manhattan_floor_cpu_ms_median"] = medians["mf_cpu_ms"]
        r["manhattan_floor_cpu_ms_median_with_pose"] = medians["mf_cpu_ms_pose"]
        r["bars"] = scene_bars(r)
        r["single_frame"]["bars"] = scene_bars(r["single_frame"])
        scenes[name] = r
        rows_posed.append(_row(name, r))
        rows_single.append(_row(name, r["single_frame"]))
        rows_timing.append(f"{name:12s} {medians['ms']:6.1f} {medians['cpu_ms']:5.1f} {medians['ms_pose']:8.1f} "
                           f"{medians['cpu_ms_pose']:9.1f} {medians['mf_cpu_ms']:6.1f} {medians['mf_cpu_ms_pose']:8.1f}")
        print(rows_posed[-1], flush=True)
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
        "pose": args.pose,
    }
    timing_bars = {
        key: bool(summary[key] <= BAR_MS)
        for key in ("ms_per_frame_median", "ms_per_frame_median_with_pose", "cpu_ms_per_frame_median",
                    "cpu_ms_per_frame_median_with_pose")
    }
    summary["bars"] = {"scenes": {n: r["bars"] for n, r in scenes.items()}, "timing": timing_bars}

    def mark(ok: bool) -> str:
        return "met" if ok else "MISSED"

    print(f"\nwith a pose ({args.pose}), as the helmet profile:\n{header}", *rows_posed, sep="\n")
    print(f"\nwithout a pose (every frame alone, the paper's per-frame polygon):\n{header}", *rows_single, sep="\n")
    print(f"\ntiming (ms per frame, median):\n{timing_header}", *rows_timing, sep="\n")
    for label, pick in ((f"with a pose ({args.pose})", lambda r: r), ("without a pose", lambda r: r["single_frame"])):
        print(f"\nbars {label} (sensed free space; errors p99 over frames): IoU median ≥ {BAR_IOU}, unsafe p99 ≤ "
              f"{BAR_UNSAFE:.0%}, floor and Manhattan ≤ {BAR_DEG}°")
        print(f"{'scene':12s} {'IoU4.5':>7s} {'':6s} {'uns99':>6s} {'':6s} {'fl99°':>6s} {'':6s} {'mh99°':>6s} {'':6s} "
              f"{'flh99 m':>7s} (no bar)")
        for n, r in scenes.items():
            f = pick(r)
            b = f["bars"]
            print(f"{n:12s} {f['iou_median_sensed']:7.3f} {mark(b['iou']):6s} {f['unsafe_p99_sensed']:6.3f} "
                  f"{mark(b['unsafe']):6s} {f['floor_err_p99_deg']:6.2f} {mark(b['floor']):6s} "
                  f"{f['manhattan_err_p99_deg']:6.2f} {mark(b['manhattan']):6s} {f['floor_height_err_p99_m']:7.3f}")
    print(f"\nmanhattan-floor + free-space, median over all scenes (bar ≤ {BAR_MS:.0f} ms): no pose "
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
