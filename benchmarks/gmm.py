"""Benchmark of the gmm-recognizer: time per 176×144 ToF frame of segmentation + features +
classification (the bar: ≤ 30 ms on 2 cores), and per 640×480 RGB-D frame.

Frames: Type II recogniser scenes of every class (``scenes.py``, seed 11), rendered once, and
consecutive frames of the crc-sim profile's sensor (the sim corridor in ToF mode, cane 0.8 m,
25° down: the frames the plugin sees in that pipeline); each frame is then recognised
``--repeats`` times with the shipped model. Reported: medians over
frames of the per-frame median wall time (``time.perf_counter``) and CPU time of the thread
(``time.thread_time``; under contention from other processes CPU time is the honest figure),
per stage and in total, and their ratio.

Usage: ``.venv/bin/python benchmarks/gmm.py [--scenes N] [--repeats N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

from navaid_plugins.gmm_recognizer.model import load_model
from navaid_plugins.gmm_recognizer.recognizer import recognise
from navaid_plugins.gmm_recognizer.scenes import CLASSES, draw_specs, render_spec

STAGES = ("cloud", "segmentation", "features", "classification")


def crc_sim_frames(n: int) -> list:
    """``n`` consecutive frames of the crc-sim profile's sensor (sim corridor, ToF, cane 0.8 m, 25° down)."""
    from navaid_plugins.sim.sensor import SimConfig, SimSensor

    sensor = SimSensor(SimConfig(scene="corridor", mode="tof", camera_height=0.8, pitch_deg=25))
    return [sensor.read() for _ in range(n)]


def measure(mode: str, n_scenes: int, repeats: int) -> dict:
    classifier = load_model()
    if mode == "crc-sim":
        frames = crc_sim_frames(3 * n_scenes * len(CLASSES) // 2)
    else:
        frames = [render_spec(s).frame for c in CLASSES for s in draw_specs(c, n_scenes, seed=11, kind="type2", mode=mode)]
    recognise(frames[0], classifier)  # compile the numba kernels outside the timing
    wall, cpu, stages = [], [], {s: [] for s in STAGES}
    for f in frames:
        w, c, st = [], [], {s: [] for s in STAGES}
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.thread_time()
            a = recognise(f, classifier)
            c.append(1e3 * (time.thread_time() - c0))
            w.append(1e3 * (time.perf_counter() - t0))
            for s in STAGES:
                st[s].append(a.timings_ms[s])
        wall.append(statistics.median(w))
        cpu.append(statistics.median(c))
        for s in STAGES:
            stages[s].append(statistics.median(st[s]))
    return {
        "frames": len(frames),
        "wall_ms": statistics.median(wall),
        "cpu_ms": statistics.median(cpu),
        "wall_ms_p90": sorted(wall)[int(0.9 * (len(wall) - 1))],
        "stages_wall_ms": {s: statistics.median(v) for s, v in stages.items()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3, help="Type II scenes per class (default 3)")
    ap.add_argument("--repeats", type=int, default=5, help="recognitions per frame (default 5)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    args = ap.parse_args()
    out = {mode: measure(mode, args.scenes, args.repeats) for mode in ("tof", "crc-sim", "rgbd")}
    print(f"{'mode':<8}{'frames':>7}{'wall ms':>9}{'CPU ms':>8}{'p90 wall':>9}  " + "  ".join(f"{s} ms" for s in STAGES))
    for mode, r in out.items():
        st = "  ".join(f"{r['stages_wall_ms'][s]:.1f}".rjust(len(s) + 3) for s in STAGES)
        print(f"{mode:<8}{r['frames']:>7}{r['wall_ms']:>9.1f}{r['cpu_ms']:>8.1f}{r['wall_ms_p90']:>9.1f}  {st}")
    bar = out["tof"]
    print(f"bar: ≤ 30 ms per 176×144 frame: median wall {bar['wall_ms']:.1f} ms, CPU {bar['cpu_ms']:.1f} ms "
          f"(wall/CPU {bar['wall_ms'] / max(bar['cpu_ms'], 1e-9):.2f})")
    crc = out["crc-sim"]
    print(f"crc-sim pipeline aim: ≤ 12 ms CPU per call: median CPU {crc['cpu_ms']:.1f} ms, wall {crc['wall_ms']:.1f} ms")
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
