"""Benchmark of the `sim` sensor: milliseconds per frame, per built-in scene and mode.

Each scene walks its loop; the first frames (scene build, textures, numba compilation) are not
timed. Figures are medians over the timed frames of wall-clock time per `read()` (the whole
frame: ray casting, shading, noise, truth, IMU) and of the process CPU time per frame (all
threads), for the defaults (stride-2 ray casting, shading on 2 threads), with shading on 1
thread, and with every pixel ray cast (stride 1); the ratios say what the partial ray casting and
the second thread save. The machine may be shared: compare ratios measured in the same run.

    .venv/bin/python benchmarks/sim.py [--frames N] [--scenes a,b] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from navaid_plugins.sim import SimConfig, SimSensor
from navaid_plugins.sim.builtin import BUILTIN_SCENES


def time_frames(config: SimConfig, frames: int, warmup: int = 3) -> tuple[float, float]:
    """Median wall and CPU milliseconds per frame."""
    sensor = SimSensor(config)
    sensor.open()
    for _ in range(warmup):
        sensor.read()
    wall, cpu = [], []
    for _ in range(frames):
        t, c = time.perf_counter(), time.process_time()
        if sensor.read() is None:
            break
        wall.append((time.perf_counter() - t) * 1e3)
        cpu.append((time.process_time() - c) * 1e3)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30, help="timed frames per scene and mode")
    ap.add_argument("--scenes", default=",".join(BUILTIN_SCENES), help="comma-separated scene names")
    ap.add_argument("--seed", type=int, default=0, help="scene seed")
    ap.add_argument("--json", action="store_true", help="print a last line of JSON")
    args = ap.parse_args()
    scenes = [s for s in args.scenes.split(",") if s]
    rows = {}
    print(f"sim sensor, {args.frames} frames per run, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'scene':<12} {'rgbd ms':>8} {'rgbd cpu':>9} {'1 thread':>9} {'stride 1':>9} {'tof ms':>7} {'tof cpu':>8}")
    for name in scenes:
        base = dict(scene=name, seed=args.seed, trajectory="loop")
        rgbd = time_frames(SimConfig(**base, mode="rgbd"), args.frames)
        single = time_frames(SimConfig(**base, mode="rgbd", render_threads=1), args.frames)
        full = time_frames(SimConfig(**base, mode="rgbd", raycast_stride=1), args.frames)
        tof = time_frames(SimConfig(**base, mode="tof"), args.frames)
        rows[name] = {
            "rgbd_ms": rgbd[0], "rgbd_cpu_ms": rgbd[1], "rgbd_1thread_ms": single[0], "rgbd_stride1_ms": full[0],
            "tof_ms": tof[0], "tof_cpu_ms": tof[1],
        }
        print(f"{name:<12} {rgbd[0]:8.1f} {rgbd[1]:9.1f} {single[0]:9.1f} {full[0]:9.1f} {tof[0]:7.1f} {tof[1]:8.1f}")
    summary = {
        "scenes": rows,
        "rgbd_ms_median": statistics.median(r["rgbd_ms"] for r in rows.values()),
        "tof_ms_median": statistics.median(r["tof_ms"] for r in rows.values()),
        "load_average": os.getloadavg()[0],
    }
    print(f"median over scenes: rgbd {summary['rgbd_ms_median']:.1f} ms/frame, tof {summary['tof_ms_median']:.1f} ms/frame")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
