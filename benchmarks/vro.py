"""Benchmark of the ``vro-ficp`` estimator (CRC paper §IV, Table I).

Figures (medians over repeated runs in this process; the machine may be shared, so absolute
timings are noisy — compare figures from the same run):

* ``fps_176x144``: frames/s of the estimator (VRO-FICP + iSAM2 pose graph on) on 176×144 sim ToF
  frames (SR4000-like: amplitude, confidence, XYZ), from the mean per-frame wall time (keyframes,
  which get extra edges, cost more than the frames between: the mean is the sustained rate);
* ``ms_640x480``: mean ms per 640×480 RGB-D frame on ``../shared/data/tum_fr1_rpy``;
* ``cpu_ms_*``: the same as process CPU time (all threads), less sensitive to other load;
  ``*_median`` the median frame's (a frame between keyframes);
* ``crc_sim``: the crc-sim profile's frames (176×144 sim ToF on the corridor walk, camera 0.8 m
  high pitched 25° down, the graph on), as the realtime pipeline's stage thread runs them: CPU
  of the calling thread per frame (``thread_cpu_ms``, what report.json's ``cpu_ms`` shows), of
  the whole process (``process_cpu_ms``: OpenCV's SIFT also runs on its worker thread), and
  ``gil_ms``, an upper bound on the time per frame the calling thread holds the GIL: its CPU
  minus the CPU inside calls that release the GIL (OpenCV functions and the numba ``nogil``
  kernels, timed by wrapping them after a warm-up; NumPy and GTSAM count as holding it);
* RPE (m/s, deg/s) on tum_fr1_rpy of the final (batch-optimised) trajectory and of dead reckoning;
* Table I: FPE (% of path length) of dead reckoning (DR) and of the pose-graph optimisation (PGO)
  on looped sim ToF walks (20–40 m) in feature-rich (Group I) and feature-sparse (Group II)
  scenes, and the error reduction ER = FPE_DR − FPE_PGO (percentage points, as the paper's
  Table I computes it), with each group's mean and standard deviation.

Usage: ``python benchmarks/vro.py [--json] [--repeats N] [--quick]``; with ``--json`` the last
line is a JSON object with at least ``fps_176x144`` and ``ms_640x480``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from navaid import RunContext, State
from navaid.metrics.trajectory import fpe, rpe
from navaid.tum import read_trajectory
from navaid_plugins.vro_ficp.table import format_table_one, table_one

ROOT = Path(__file__).resolve().parents[1]
TUM = ROOT / ".." / "shared" / "data" / "tum_fr1_rpy"

#: (scene, seed, feature_sparse, laps) of the Table I loops: Group I feature-rich, Group II
#: sparse. The doorway scene's loop is 15 m, so it is walked twice: every loop is then 24–30 m,
#: within the paper's 20–40 m.
LOOPS = [
    ("corridor", 0, False, 1),
    ("office", 0, False, 1),
    ("cluttered", 0, False, 1),
    ("doorway", 0, False, 2),
    ("corridor", 0, True, 1),
    ("office", 0, True, 1),
    ("doorway", 0, True, 2),
]
QUICK_LOOPS = [("doorway", 0, False, 1), ("doorway", 0, True, 1)]


def _sim_frames(scene: str, seed: int, sparse: bool, frames: int | None = None, laps: int = 1) -> list:
    """The sim sensor's ToF frames of a looped walk, cane-height camera (SR4000-like)."""
    from navaid_plugins.sim import SimSensor

    config = SimSensor.Config(
        scene=scene, seed=seed, trajectory="loop", mode="tof", feature_sparse=sparse,
        camera_height=0.8, pitch_deg=20.0, frames=frames, laps=laps,
    )
    sensor = SimSensor(config)
    sensor.open()
    out = []
    try:
        while (frame := sensor.read()) is not None:
            frame.truth = None  # only the pose ground truth is needed here
            out.append(frame)
    finally:
        sensor.close()
    return out


def _tum_frames() -> list:
    from navaid_plugins.recording import RecordingSensor

    sensor = RecordingSensor(RecordingSensor.Config(path=str(TUM)))
    sensor.open()
    out = []
    try:
        while (frame := sensor.read()) is not None:
            out.append(frame)
    finally:
        sensor.close()
    return out


def run_estimator(frames: list, out_dir: Path, **config) -> dict:
    """Run vro-ficp over ``frames``; per-frame times (ms), the final poses, the DR trajectory."""
    from navaid_plugins.vro_ficp import VroFicpEstimator

    est = VroFicpEstimator(VroFicpEstimator.Config(**config), RunContext(out_dir=out_dir))
    est.open()
    times, cpu = [], []
    for frame in frames:
        t0, c0 = time.perf_counter(), time.process_time()
        est.process(State(frame))
        times.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    t0 = time.perf_counter()
    result = est.finish()
    finish_ms = (time.perf_counter() - t0) * 1e3
    est.close()
    stamps = np.array([f.timestamp for f in frames])
    gt = (stamps, np.array([f.ground_truth_pose for f in frames]))
    pgo = (stamps, np.array([result["poses"][f.index] for f in frames])) if "poses" in result else None
    dr = read_trajectory(out_dir / "trajectory_dead_reckoning.tum")
    return {"ms": times[1:], "cpu_ms": cpu[1:], "finish_ms": finish_ms, "pgo": pgo, "dr": dr, "gt": gt, "report": result}


def _crc_sim_frames(frames: int = 150) -> list:
    """The crc-sim profile's sensor frames: sim ToF on the corridor, camera 0.8 m high, 25° down."""
    from navaid_plugins.sim import SimSensor

    sensor = SimSensor(SimSensor.Config(scene="corridor", mode="tof", camera_height=0.8, pitch_deg=25.0, frames=frames))
    sensor.open()
    out = []
    try:
        while (frame := sensor.read()) is not None:
            frame.truth = None
            out.append(frame)
    finally:
        sensor.close()
    return out


#: thread CPU (s) spent inside calls that release the GIL, once :func:`_wrap_gil_releasing` ran
_GIL_FREE_S = [0.0]


def _timed(fn):
    def call(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            _GIL_FREE_S[0] += time.thread_time() - t0
    return call


def _wrap_gil_releasing(est) -> None:
    """Wrap the calls of ``est`` that release the GIL (its SIFT; the OpenCV functions vro-ficp
    calls and the numba kernels its modules call from Python, wrapped once per process) so that
    their thread CPU adds up in :data:`_GIL_FREE_S`. Only after a warm-up: a compiled kernel
    keeps the callees it was compiled with."""
    import importlib
    import pkgutil

    import cv2
    import numba

    import navaid_plugins.vro_ficp as pkg

    if not getattr(pkg, "_benchmark_wrapped", False):
        for info in pkgutil.iter_modules(pkg.__path__):
            module = importlib.import_module(f"{pkg.__name__}.{info.name}")
            for name, value in list(vars(module).items()):
                if isinstance(value, numba.core.registry.CPUDispatcher):
                    setattr(module, name, _timed(value))
        for name in ("GaussianBlur", "erode", "convexHull", "resize", "cvtColor"):
            setattr(cv2, name, _timed(getattr(cv2, name)))
        pkg._benchmark_wrapped = True

    class TimedSift:
        def __init__(self, sift):
            self.detectAndCompute = _timed(sift.detectAndCompute)

    for detector in (est._detector_tof, est._detector_rgbd):
        detector._sift = TimedSift(detector._sift)


def crc_sim_costs(frames: list, warm_up: int = 5) -> dict:
    """Per-frame CPU of vro-ficp on ``frames`` (means over the frames after ``warm_up``): the
    calling thread's, the process's, and the upper bound on the GIL-held part (see the module
    docstring). Run it after the other figures: it leaves the wrappers in place."""
    from navaid_plugins.vro_ficp import VroFicpEstimator

    est = VroFicpEstimator(VroFicpEstimator.Config(pose_graph=True), RunContext(out_dir=None))
    est.open()
    for frame in frames[:warm_up]:
        est.process(State(frame))
    _wrap_gil_releasing(est)
    thread, process, free = [], [], []
    for frame in frames[warm_up:]:
        t0, p0, f0 = time.thread_time(), time.process_time(), _GIL_FREE_S[0]
        est.process(State(frame))
        thread.append((time.thread_time() - t0) * 1e3)
        process.append((time.process_time() - p0) * 1e3)
        free.append((_GIL_FREE_S[0] - f0) * 1e3)
    est.close()
    return {
        "thread_cpu_ms": statistics.fmean(thread),
        "thread_cpu_ms_median": statistics.median(thread),
        "process_cpu_ms": statistics.fmean(process),
        "gil_ms": statistics.fmean(t - f for t, f in zip(thread, free)),
    }


def _timing(figures: dict, size: str, runs: list[dict]) -> None:
    """Per-frame wall and CPU ms of repeated runs into ``figures``: medians over the runs of each
    run's mean (``ms_<size>``, ``cpu_ms_<size>``) and of each run's median frame (``*_median``)."""
    for key, name in (("ms", f"ms_{size}"), ("cpu_ms", f"cpu_ms_{size}")):
        figures[name] = statistics.median(statistics.fmean(r[key]) for r in runs)
        figures[f"{name}_median"] = statistics.median(statistics.median(r[key]) for r in runs)
    figures[f"finish_ms_{size}"] = statistics.median(r["finish_ms"] for r in runs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print a JSON line last")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (median taken)")
    parser.add_argument("--quick", action="store_true", help="two short loops only (smoke run)")
    args = parser.parse_args(argv)
    figures: dict = {}
    with TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # -- 176×144 ToF frames/s with the pose graph on
        tof = _sim_frames("corridor", 0, False, frames=150)
        runs = [run_estimator(tof, tmp, pose_graph=True) for _ in range(args.repeats)]
        _timing(figures, "176x144", runs)
        figures["fps_176x144"] = 1e3 / figures["ms_176x144"]
        figures["cpu_fps_176x144"] = 1e3 / figures["cpu_ms_176x144"]
        print(
            f"176×144 ToF, PGO on: {figures['ms_176x144']:.1f} ms/frame wall = {figures['fps_176x144']:.1f} frames/s (bar ≥ 54), "
            f"CPU {figures['cpu_ms_176x144']:.1f} ms/frame = {figures['cpu_fps_176x144']:.1f} frames/s; "
            f"median frame {figures['ms_176x144_median']:.1f} ms wall, {figures['cpu_ms_176x144_median']:.1f} ms CPU"
        )
        # -- 640×480 RGB-D and RPE on TUM fr1/rpy
        if TUM.exists():
            frames = _tum_frames()
            runs = [run_estimator(frames, tmp) for _ in range(args.repeats)]
            _timing(figures, "640x480", runs)
            print(
                f"640×480 RGB-D: {figures['ms_640x480']:.1f} ms/frame wall (bar ≤ 50), CPU {figures['cpu_ms_640x480']:.1f} ms/frame; "
                f"median frame {figures['ms_640x480_median']:.1f} ms wall, {figures['cpu_ms_640x480_median']:.1f} ms CPU"
            )
            r = runs[0]
            pgo_t, pgo_r, _ = rpe(r["pgo"], r["gt"])
            dr_t, dr_r, _ = rpe(r["dr"], r["gt"])
            figures["rpe_tum_fr1_rpy"] = {"pgo_m_s": pgo_t, "pgo_deg_s": pgo_r, "dr_m_s": dr_t, "dr_deg_s": dr_r}
            print("tum_fr1_rpy RPE (bar ≤ 0.05 m/s, ≤ 3 deg/s, PGO never worse than DR):")
            print(f"  {'':4} {'m/s':>7} {'deg/s':>6}\n  {'DR':4} {dr_t:7.4f} {dr_r:6.2f}\n  {'PGO':4} {pgo_t:7.4f} {pgo_r:6.2f}")
        else:
            figures["ms_640x480"] = None
            print(f"{TUM} is absent: no 640×480 timing or RPE", file=sys.stderr)
        # -- Table I on sim ToF loops
        rows = []
        for scene, seed, sparse, laps in QUICK_LOOPS if args.quick else LOOPS:
            frames = _sim_frames(scene, seed, sparse, laps=laps)
            r = run_estimator(frames, tmp)
            p = r["gt"][1][:, :3, 3]
            rows.append({
                "scene": scene if laps == 1 else f"{scene} ×{laps}", "seed": seed, "sparse": sparse,
                "length_m": float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))),
                "fpe_dr": fpe(r["dr"], r["gt"]), "fpe_pgo": fpe(r["pgo"], r["gt"]),
            })
            print(f"loop {scene} sparse={sparse}: {rows[-1]['length_m']:.1f} m, FPE DR {rows[-1]['fpe_dr']:.2f} %, PGO {rows[-1]['fpe_pgo']:.2f} %")
        figures["table_1"] = table_one(rows)
        print("\nTable I — FPE [% of path length] on sim ToF loops")
        print(format_table_one(figures["table_1"]))
    # -- crc-sim frames as the pipeline's stage thread runs them (last: it wraps functions)
    crc = _crc_sim_frames()
    runs = [crc_sim_costs(crc) for _ in range(args.repeats)]
    figures["crc_sim"] = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
    c = figures["crc_sim"]
    print(
        f"\ncrc-sim frames (176×144 ToF, corridor, 0.8 m, 25° down, PGO on): {c['thread_cpu_ms']:.1f} ms CPU/frame on the calling thread "
        f"(median frame {c['thread_cpu_ms_median']:.1f}), {c['process_cpu_ms']:.1f} ms process CPU; GIL held ≤ {c['gil_ms']:.1f} ms/frame"
    )
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
