"""Benchmark of the `sim` sensor: milliseconds per frame, per stage, scene and mode.

First the per-stage breakdown of the corridor loop in 640×480 RGB-D and 176×144 ToF: medians
over the timed frames of the wall-clock and process CPU milliseconds (all threads) of each stage
of `read()` (pose, world rays, Open3D ray casting with the stride-2 upsampling, shading, truth,
noise, IMU), of `read()` as a whole, of the free-space truth polygons (`free_space_abs` and
`free_space_sensed_abs`, computed on first access: a run that scores free space pays them, others
do not) and of the complete frame (read() + the polygons). Then, per built-in scene, the complete
frame with the defaults (stride-2 ray casting, shading on 2 threads), with shading on 1 thread,
with every pixel ray cast (stride 1), and in ToF mode. The first frames (scene build, textures,
numba compilation) are not timed. The machine may be shared: CPU time is the figure that load
does not inflate; compare ratios measured in the same run.

    .venv/bin/python benchmarks/sim.py [--frames N] [--scenes a,b | --scenes none] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from navaid_plugins.sim import SimConfig, SimSensor
from navaid_plugins.sim.builtin import BUILTIN_SCENES

STAGES = ("pose", "rays", "ray casting", "shading", "truth", "noise", "imu")
FREE_SPACE = "free-space truth"


def time_frames(config: SimConfig, frames: int, warmup: int = 3) -> dict[str, dict[str, float]]:
    """{"wall": {stage: median ms}, "cpu": {stage: median ms}} over ``frames`` frames, with the
    stages of :data:`STAGES`, ``other`` (read() outside them), ``read``, the free-space truth
    and ``frame`` (read + free-space truth)."""
    sensor = SimSensor(config)
    sensor.open()
    for _ in range(warmup):
        sensor.read().truth["free_space_abs"]
    per_frame: dict[str, dict[str, list[float]]] = {"wall": {}, "cpu": {}}
    for _ in range(frames):
        t, c = time.perf_counter(), time.process_time()
        frame = sensor.read()
        if frame is None:
            break
        t1, c1 = time.perf_counter(), time.process_time()
        frame.truth["free_space_abs"], frame.truth.get("free_space_sensed_abs")
        t2, c2 = time.perf_counter(), time.process_time()
        for kind, stages, read, free in (
            ("wall", sensor.clock.wall_ms, (t1 - t) * 1e3, (t2 - t1) * 1e3),
            ("cpu", sensor.clock.cpu_ms, (c1 - c) * 1e3, (c2 - c1) * 1e3),
        ):
            values = {s: stages.get(s, 0.0) for s in STAGES}
            values.update(other=read - sum(values.values()), read=read, **{FREE_SPACE: free}, frame=read + free)
            for k, v in values.items():
                per_frame[kind].setdefault(k, []).append(v)
    sensor.close()
    return {kind: {k: statistics.median(v) for k, v in d.items()} for kind, d in per_frame.items()}


def print_breakdown(runs: dict[str, dict[str, dict[str, float]]]) -> None:
    names = list(runs)
    print(f"{'stage (median ms/frame)':<26}" + "".join(f"  {n + ' wall':>18}  {n + ' CPU':>18}" for n in names))
    for stage in (*STAGES, "other", "read", FREE_SPACE, "frame"):
        label = {"read": "= read()", FREE_SPACE: "+ free-space truth", "frame": "= complete frame"}.get(stage, "  " + stage)
        print(f"{label:<26}" + "".join(f"  {runs[n]['wall'][stage]:18.2f}  {runs[n]['cpu'][stage]:18.2f}" for n in names))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30, help="timed frames per scene and mode")
    ap.add_argument("--scenes", default=",".join(BUILTIN_SCENES), help="comma-separated scenes of the per-scene table ('none': skip it)")
    ap.add_argument("--seed", type=int, default=0, help="scene seed")
    ap.add_argument("--json", action="store_true", help="print a last line of JSON")
    args = ap.parse_args()
    print(f"sim sensor, {args.frames} frames per run, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    base = dict(scene="corridor", seed=args.seed, trajectory="loop")
    breakdown = {
        "rgbd 640x480": time_frames(SimConfig(**base, mode="rgbd"), args.frames),
        "tof 176x144": time_frames(SimConfig(**base, mode="tof"), args.frames),
    }
    print("\ncorridor loop, per stage:")
    print_breakdown(breakdown)
    for name, run in breakdown.items():
        print(f"{name}: complete frame {run['wall']['frame']:.1f} ms wall, {run['cpu']['frame']:.1f} ms CPU "
              f"(read() alone {run['wall']['read']:.1f} ms wall, {run['cpu']['read']:.1f} ms CPU)")

    scenes = [s for s in args.scenes.split(",") if s and s != "none"]
    rows = {}
    if scenes:
        print("\ncomplete frame (read() + free-space truth) per scene, median ms/frame:")
        print(f"{'scene':<12} {'rgbd ms':>8} {'rgbd cpu':>9} {'1 thread':>9} {'stride 1':>9} {'tof ms':>7} {'tof cpu':>8}")
    for name in scenes:
        scene = dict(base, scene=name)
        rgbd = time_frames(SimConfig(**scene, mode="rgbd"), args.frames)
        single = time_frames(SimConfig(**scene, mode="rgbd", render_threads=1), args.frames)
        full = time_frames(SimConfig(**scene, mode="rgbd", raycast_stride=1), args.frames)
        tof = time_frames(SimConfig(**scene, mode="tof"), args.frames)
        rows[name] = {
            "rgbd_ms": rgbd["wall"]["frame"], "rgbd_cpu_ms": rgbd["cpu"]["frame"], "rgbd_read_ms": rgbd["wall"]["read"],
            "rgbd_1thread_ms": single["wall"]["frame"], "rgbd_stride1_ms": full["wall"]["frame"],
            "tof_ms": tof["wall"]["frame"], "tof_cpu_ms": tof["cpu"]["frame"], "tof_read_ms": tof["wall"]["read"],
        }
        r = rows[name]
        print(f"{name:<12} {r['rgbd_ms']:8.1f} {r['rgbd_cpu_ms']:9.1f} {r['rgbd_1thread_ms']:9.1f} {r['rgbd_stride1_ms']:9.1f} "
              f"{r['tof_ms']:7.1f} {r['tof_cpu_ms']:8.1f}")
    summary = {
        "corridor": {name.split()[0]: run for name, run in breakdown.items()},
        "rgbd_frame_ms": breakdown["rgbd 640x480"]["wall"]["frame"],
        "rgbd_frame_cpu_ms": breakdown["rgbd 640x480"]["cpu"]["frame"],
        "tof_frame_ms": breakdown["tof 176x144"]["wall"]["frame"],
        "tof_frame_cpu_ms": breakdown["tof 176x144"]["cpu"]["frame"],
        "scenes": rows,
        "load_average": os.getloadavg()[0],
    }
    if rows:
        summary["rgbd_ms_median"] = statistics.median(r["rgbd_ms"] for r in rows.values())
        summary["tof_ms_median"] = statistics.median(r["tof_ms"] for r in rows.values())
        print(f"median over scenes: rgbd {summary['rgbd_ms_median']:.1f} ms/frame, tof {summary['tof_ms_median']:.1f} ms/frame")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
