"""End to end, realtime: the shipped sim profiles as a user runs them (``navaid run``), on 2 cores.

helmet-sim (640x480 RGB-D, dense odometry, Manhattan floor, free space, guidance, phosphenes,
truth metrics) and crc-sim (176x144 ToF, VRO-FICP, free space, guidance, rolling tip against the
real ``navaid cane-emulator`` on a pty, speech to WAV) on the sim corridor walk. Prints, per
profile, the median over the repeats of: frames processed per second, end-to-end latency p50/p95
(frame received -> first output done, ms), frames dropped, and each stage's median wall and CPU
time per call (ms), from each run's report.json. Issue 11's bars: helmet-sim >= 25 frames/s with
end-to-end p95 <= 60 ms; crc-sim >= 30 frames/s.

    .venv/bin/python benchmarks/e2e.py [--frames N] [--repeats R] [--profile NAME ...] [--set K=V ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAVAID = ROOT / ".venv" / "bin" / "navaid"
BARS = {"helmet-sim": {"fps": 25.0, "e2e_p95_ms": 60.0}, "crc-sim": {"fps": 30.0}}


def _start_emulator(duration_s: float) -> tuple[subprocess.Popen, str]:
    """The cane emulator process and the pty path it prints on its first line."""
    proc = subprocess.Popen(
        [str(NAVAID), "cane-emulator", "--user", "follow", "--duration", str(duration_s)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )
    line = proc.stdout.readline().strip()
    if not line.startswith("PORT "):
        proc.kill()
        raise RuntimeError(f"the cane emulator did not print its port (got {line!r})")
    return proc, line.split(" ", 1)[1]


def _run(profile: str, frames: int, out: Path, settings: list[str]) -> dict:
    """One realtime run (with ``settings``, ``--set`` overrides); returns its report.json."""
    args = [str(NAVAID), "-q", "run", str(ROOT / "profiles" / f"{profile}.yaml"), "--mode", "realtime",
            "--max-frames", str(frames), "--out", str(out), "--no-progress"]
    for setting in settings:
        args += ["--set", setting]
    emulator = None
    if profile.startswith("crc"):
        emulator, port = _start_emulator(frames / 30.0 + 60.0)
        args += ["--set", f"outputs.0.port={port}"]
    try:
        done = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=1800)
    finally:
        if emulator is not None:
            emulator.kill()
            emulator.wait(timeout=10)
    if done.returncode != 0:
        raise RuntimeError(f"{profile}: navaid run exited {done.returncode}: {done.stderr.strip()[-2000:]}")
    return json.loads((out / "report.json").read_text())


def _figures(report: dict) -> dict:
    first_output = report["latency_ms"].get("end_to_end", {})
    stages = {
        key: {"wall_ms": report["latency_ms"][key]["p50"], "cpu_ms": report["cpu_ms"].get(key, {}).get("p50")}
        for key in report["cpu_ms"]
    }
    return {
        "fps": report["fps"] or 0.0,
        "e2e_p50_ms": first_output.get("p50"),
        "e2e_p95_ms": first_output.get("p95"),
        "frames": report["frames"],
        "dropped": report["dropped"],
        "stages": stages,
    }


def _median(runs: list[dict]) -> dict:
    out = {k: statistics.median(r[k] for r in runs) for k in ("fps", "e2e_p50_ms", "e2e_p95_ms", "frames", "dropped")}
    out["stages"] = {
        key: {m: statistics.median(r["stages"][key][m] for r in runs) for m in ("wall_ms", "cpu_ms")}
        for key in runs[0]["stages"]
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300, help="frames per run (the sim runs at 30 Hz)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per profile (medians reported)")
    parser.add_argument("--profile", action="append", choices=sorted(BARS), help="only these profiles (repeatable)")
    parser.add_argument("--set", action="append", default=[], metavar="K=V",
                        help="override a profile value in every run, as `navaid run --set` (e.g. "
                        "'run.processes=[sim,gmm-recognizer]'; repeatable)")
    parser.add_argument("--json", action="store_true", help="print a JSON line last")
    args = parser.parse_args()
    results = {}
    with tempfile.TemporaryDirectory(prefix="navaid-e2e-") as tmp:
        for profile in args.profile or sorted(BARS, reverse=True):
            runs = [_figures(_run(profile, args.frames, Path(tmp) / f"{profile}-{i}", args.set)) for i in range(args.repeats)]
            results[profile] = _median(runs)
    for profile, r in results.items():
        bar = BARS[profile]
        verdict = "met" if r["fps"] >= bar["fps"] and r["e2e_p95_ms"] <= bar.get("e2e_p95_ms", float("inf")) else "MISSED"
        print(f"\n{profile}: {r['fps']:.1f} frames/s, end to end p50 {r['e2e_p50_ms']:.0f} ms p95 {r['e2e_p95_ms']:.0f} ms, "
              f"{r['frames']:.0f} processed, {r['dropped']:.0f} dropped  (bar: >= {bar['fps']:.0f} fps"
              + (f", p95 <= {bar['e2e_p95_ms']:.0f} ms" if "e2e_p95_ms" in bar else "") + f": {verdict})")
        print(f"  {'stage':<28}{'wall p50 ms':>12}{'CPU p50 ms':>12}")
        for key, s in r["stages"].items():
            print(f"  {key:<28}{s['wall_ms']:>12.1f}{s['cpu_ms']:>12.1f}")
    if args.json:
        print(json.dumps(results))


if __name__ == "__main__":
    main()
