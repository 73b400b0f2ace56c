"""Dense RGB-D odometry: ``dense-odometry`` against Open3D's three tensor odometry methods.

On a TUM fr1/rpy folder (default ``../shared/data/tum_fr1_rpy``: fast hand-held rotation) each
method runs through the whole pipeline (``recording`` sensor → estimator, offline) ``--repeats``
times, round-robin so the machine's load affects every method alike. Reported per method:

* ATE RMSE (m, SE(3)-aligned) and RPE (m/s, deg/s; pairs 1 s apart), TUM definitions
  (:mod:`navaid.metrics.trajectory`), against the sensor's ground truth (groundtruth.tum);
* ms/frame: the median over repeats of the estimator's median per-frame latency inside the plugin
  (report.json ``latency_ms``), so image decoding is not counted;
* CPU ms/frame: the median over frames of the process CPU time (all threads) one ``process`` call
  takes, the plugin called directly on the decoded frames: unlike wall time it hardly depends
  on what else the machine runs (wall time ≈ CPU time for a single-threaded estimator on an idle
  core; a multi-threaded one can take less wall time than CPU time);
* ATE on a short sequence (default ``tum_fr1_desk_9f``, 9 frames: too short for a 1 s RPE);
* ratios to the best Open3D method, per figure (our value / the smallest Open3D value).

    .venv/bin/python benchmarks/odometry.py [--repeats 3] [--rpy DIR] [--short DIR] [--json]

The issue's held-out fr1/rpy frames are not in ../shared/data: given a TUM folder of them,
``--rpy DIR`` measures the same table (and the ratios to Open3D) on it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from navaid import RunContext, State  # noqa: E402
from navaid.metrics.trajectory import evaluate  # noqa: E402
from navaid.registry import get_registry  # noqa: E402
from navaid.testing import run_profile  # noqa: E402
from navaid.tum import read_trajectory  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"

#: label → estimator entry of the profile
METHODS: dict[str, dict] = {
    "dense-odometry": {"plugin": "dense-odometry"},
    "open3d Hybrid": {"plugin": "open3d-odometry", "method": "Hybrid"},
    "open3d Intensity": {"plugin": "open3d-odometry", "method": "Intensity"},
    "open3d PointToPlane": {"plugin": "open3d-odometry", "method": "PointToPlane"},
}


#: (start, step) of the faster-rotation stand-ins for the held-out frames: fr1/rpy at 15 Hz from
#: frame 0 and from frame 1, and at 10 Hz (2× and 3× the inter-frame rotation)
STAND_INS = ((0, 2), (1, 2), (0, 3))


def run_once(estimator: dict, recording: Path, out: Path, start: int = 0, step: int = 1) -> tuple[dict, float, dict]:
    """(metrics as a dict, the estimator's median ms/frame, its report section) of one run of
    every ``step``-th frame from frame ``start``."""
    sensor = {"plugin": "recording", "path": str(recording), "start": start, "step": step}
    profile = {"name": "odometry-benchmark", "sensor": sensor, "estimators": [estimator]}
    result = run_profile(profile, out_dir=out)
    if result.report["errors"]:
        raise RuntimeError(f"{estimator}: {result.report['errors'][:3]}")
    est = read_trajectory(out / "trajectory.tum")
    gt = read_trajectory(out / "groundtruth.tum")
    metrics = evaluate(est, gt).to_json()
    ms = float(result.report["latency_ms"][estimator["plugin"]]["p50"])
    return metrics, ms, result.report["plugins"].get(estimator["plugin"], {})


def cpu_ms_per_frame(estimator: dict, recording: Path) -> float:
    """Median process CPU time (ms) of one ``process`` call over the recording's frames (first excluded)."""
    from navaid_plugins.recording import RecordingConfig, RecordingSensor

    sensor = RecordingSensor(RecordingConfig(path=str(recording)), RunContext())
    frames = []
    while (frame := sensor.read()) is not None:
        frames.append(frame)
    sensor.close()
    cls = get_registry().get(estimator["plugin"])
    plugin = cls(cls.Config(**{k: v for k, v in estimator.items() if k != "plugin"}), RunContext())
    plugin.open()
    cpu = []
    for frame in frames:
        t0 = time.process_time()
        plugin.process(State(frame))
        cpu.append(time.process_time() - t0)
    plugin.close()
    return 1e3 * statistics.median(cpu[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="runs per method on the long sequence (median ms/frame)")
    parser.add_argument("--rpy", type=Path, default=DATA / "tum_fr1_rpy", help="TUM folder for ATE, RPE and timing")
    parser.add_argument("--short", type=Path, default=DATA / "tum_fr1_desk_9f", help="short TUM folder for ATE only")
    parser.add_argument("--stand-ins", action="store_true", help="also the faster-rotation stand-ins for the held-out frames "
                        "(every 2nd frame from frame 0 and 1, every 3rd frame; one run each)")
    parser.add_argument("--json", action="store_true", help="print a JSON line last")
    args = parser.parse_args()
    if not args.rpy.exists():
        sys.exit(f"no {args.rpy}: give --rpy DIR")

    metrics: dict[str, dict] = {}
    times: dict[str, list[float]] = {label: [] for label in METHODS}
    reports: dict[str, dict] = {}
    short_ate: dict[str, float | None] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            for label, estimator in METHODS.items():
                m, ms, report = run_once(estimator, args.rpy, Path(tmp) / f"{label}-{rep}")
                metrics.setdefault(label, m)  # offline runs are deterministic: the first is kept
                times[label].append(ms)
                reports[label] = report
        for label, estimator in METHODS.items():
            if args.short.exists():
                m, _, _ = run_once(estimator, args.short, Path(tmp) / f"{label}-short")
                short_ate[label] = m["ate_rmse_m"]
            else:
                short_ate[label] = None
        stand_ins = {}
        for start, step in STAND_INS if args.stand_ins else ():
            stand_ins[f"{start}:{step}"] = {
                label: run_once(estimator, args.rpy, Path(tmp) / f"{label}-{start}-{step}", start, step)[0]
                for label, estimator in METHODS.items()
            }

    cpu = {label: cpu_ms_per_frame(estimator, args.rpy) for label, estimator in METHODS.items()}
    rows = []
    for label in METHODS:
        m = metrics[label]
        rows.append(
            {
                "method": label,
                "ate_m": m["ate_rmse_m"],
                "rpe_m_s": m["rpe_trans_m_s"],
                "rpe_deg_s": m["rpe_rot_deg_s"],
                "ms_per_frame": statistics.median(times[label]),
                "ms_per_frame_runs": times[label],
                "cpu_ms_per_frame": cpu[label],
                "short_ate_m": short_ate[label],
                "tracking_losses": reports[label].get("tracking_losses"),
            }
        )
    open3d_rows = [r for r in rows if r["method"].startswith("open3d")]
    ours = rows[0]
    figures = ("ate_m", "rpe_m_s", "rpe_deg_s", "ms_per_frame", "cpu_ms_per_frame", "short_ate_m")
    best = {f: min(r[f] for r in open3d_rows if r[f] is not None) if any(r[f] is not None for r in open3d_rows) else None for f in figures}
    ratios = {f: (ours[f] / best[f]) if ours[f] is not None and best[f] else None for f in figures}

    print(f"sequence {args.rpy.name} ({metrics['dense-odometry']['matched_poses']} poses, "
          f"{metrics['dense-odometry']['duration_s']:.2f} s), short {args.short.name}; {args.repeats} repeats")
    header = f"{'method':22s} {'ATE m':>8s} {'RPE m/s':>8s} {'RPE °/s':>8s} {'ms/frame':>9s} {'CPU ms':>8s} {'ATE short':>9s}"
    print(header)
    print("-" * len(header))

    def fmt(v, spec):
        return format(v, spec) if v is not None else "n/a".rjust(len(format(0.0, spec)))

    for r in rows:
        print(f"{r['method']:22s} {fmt(r['ate_m'], '8.4f')} {fmt(r['rpe_m_s'], '8.4f')} {fmt(r['rpe_deg_s'], '8.2f')} "
              f"{fmt(r['ms_per_frame'], '9.1f')} {fmt(r['cpu_ms_per_frame'], '8.1f')} {fmt(r['short_ate_m'], '9.4f')}")
    print(f"{'ours / best Open3D':22s} {fmt(ratios['ate_m'], '8.2f')} {fmt(ratios['rpe_m_s'], '8.2f')} {fmt(ratios['rpe_deg_s'], '8.2f')} "
          f"{fmt(ratios['ms_per_frame'], '9.2f')} {fmt(ratios['cpu_ms_per_frame'], '8.2f')} {fmt(ratios['short_ate_m'], '9.2f')}")
    stand_in_rows = _print_stand_ins(stand_ins) if stand_ins else []
    if args.json:
        print(json.dumps({"sequence": str(args.rpy), "short": str(args.short), "repeats": args.repeats, "rows": rows, "best_open3d": best,
                          "ratios": ratios, "stand_ins": stand_in_rows}))


def _print_stand_ins(stand_ins: dict[str, dict[str, dict]]) -> list[dict]:
    """Print ours, the best Open3D value and their ratio per figure for each stand-in; the rows."""
    figures = (("ate_rmse_m", "ATE m"), ("rpe_trans_m_s", "RPE m/s"), ("rpe_rot_deg_s", "RPE °/s"))
    print("\nstand-ins for the held-out frames (start:step of the frames; one run each): ours / best Open3D (ratio)")
    rows = []
    for key, by_method in stand_ins.items():
        ours = by_method["dense-odometry"]
        row = {"frames": key}
        cells = []
        for name, label in figures:
            best = min(m[name] for method, m in by_method.items() if method.startswith("open3d") and m[name] is not None)
            row[name], row[f"best_open3d_{name}"], row[f"ratio_{name}"] = ours[name], best, ours[name] / best
            cells.append(f"{label} {ours[name]:.4f} / {best:.4f} ({ours[name] / best:.2f})")
        rows.append(row)
        print(f"  {key:5s} " + "   ".join(cells))
    return rows


if __name__ == "__main__":
    main()
