"""Benchmark of the CRC's outputs: slip → passive, watchdog latency after kill -9, speech latency.

Every figure is measured on the real parts: the ``navaid cane-emulator`` process on a pty, the
``rolling-tip`` plugin over pyserial, espeak-ng writing WAVs. The guidance comes from the small
in-test plugins of ``tests/cane`` (the guidance plugin is not part of this issue).

* ``slip_to_passive_ms``: emulator ``--user follow-then-swing``; slip onset (first |true slip|
  > 2°/s while the clutch is engaged) to the arrival of the host's passive command, as the
  emulator measures it. One emulator + one run per trial.
* ``watchdog_latency_ms``: a navaid process steering the cane is killed with SIGKILL; last
  heartbeat to clutch released, as the emulator measures it. One emulator, a new host per trial.
* ``speech_latency_ms``: state reaching the output → espeak-ng started, for states handed to the speech
  output that each bring a changed obstacle (idle speaker: WAVs not paced, no minimum interval);
  ``speech_latency_run_ms``: end to end inside realtime runs (a stairway approached, an
  obstacle appearing: frame received by the core → espeak-ng started, default pacing);
  ``burst_utterances``: utterances from 100 messages submitted in 1 s (default pacing).

Usage: ``.venv/bin/python benchmarks/cane.py [--trials N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "cane"))
sys.path.insert(0, str(ROOT / "tests" / "speech"))

from cane_emulator_process import EmulatorProcess  # noqa: E402
from cane_guidance_plugins import PacedFrames, build_pipeline  # noqa: E402
from speech_scene_plugins import ApproachScene  # noqa: E402

from navaid import Frame, Intrinsics, Obstacle, State  # noqa: E402
from navaid.pipeline import Pipeline  # noqa: E402
from navaid.plugin import RunContext  # noqa: E402
from navaid.scheduler import Runner  # noqa: E402


def slip_trials(n: int) -> list[float]:
    values = []
    for _ in range(n):
        emu = EmulatorProcess("--user", "follow-then-swing", "--follow-s", "1.5")
        try:
            Runner(build_pipeline(emu.port, frames=90), mode="realtime").run()
        finally:
            final = emu.stop()
        if final["slip_to_passive_ms"] is not None:
            values.append(final["slip_to_passive_ms"])
    return values


def watchdog_trials(n: int) -> list[float]:
    values = []
    emu = EmulatorProcess("--user", "follow")
    try:
        for trial in range(n):
            host = subprocess.Popen(
                [sys.executable, str(ROOT / "tests" / "cane" / "run_pipeline.py"), emu.port, "60"],
                stdout=subprocess.PIPE,
                text=True,
            )
            try:
                host.stdout.readline()
                emu.wait_for(lambda s: s["clutch_engaged"], timeout=20)
                time.sleep(0.3)
                os.kill(host.pid, signal.SIGKILL)
                host.wait(timeout=5)
                status = emu.wait_for(lambda s, k=trial: s["watchdog_trips"] >= k + 1, timeout=5)
                values.append(status["watchdog_latency_ms"])
            finally:
                if host.poll() is None:
                    host.kill()
    finally:
        emu.stop()
    return values


def speech_trials(n: int) -> tuple[list[float], int]:
    from navaid_plugins.speech import Message, Priority, SpeechOutput

    intr = Intrinsics(8, 6, 5.0, 5.0, 4.0, 3.0)
    with tempfile.TemporaryDirectory() as tmp:
        out = SpeechOutput(SpeechOutput.Config(wav_dir="wav", wav_realtime=False, min_interval_s=0.0, key_interval_s=0.0, repeat_s=0.0), RunContext(out_dir=Path(tmp)))
        out.open()
        try:
            for i in range(n):
                state = State(Frame(index=i, timestamp=i, intrinsics=intr), t_received=time.perf_counter())
                distance, bearing = 0.5 + 0.5 * (i % 4), math.radians(30 if i % 2 else -30)
                state.obstacles = [Obstacle([0, 0, 1], [[0, 0]] * 4, 0.5, distance, bearing)]
                out.emit(state)
                time.sleep(0.4)
            out.finish()
        finally:
            out.close()
        latencies = [r["latency_ms"] for r in map(json.loads, (Path(tmp) / "speech.jsonl").read_text().splitlines()) if r["spoken"]]
    with tempfile.TemporaryDirectory() as tmp:
        out = SpeechOutput(SpeechOutput.Config(wav_dir="wav"), RunContext(out_dir=Path(tmp)))
        out.open()
        try:
            t0 = time.perf_counter()
            for i in range(100):
                now = time.perf_counter()
                prio = Priority.SAFETY if i % 3 == 0 else Priority.NAVIGATION
                out.submit(Message(f"message number {i}", prio, f"key{i % 4}", now, now))
                time.sleep(max(0.0, t0 + (i + 1) * 0.01 - time.perf_counter()))
            burst = out.finish()["utterances"]
        finally:
            out.close()
    return latencies, burst


def speech_run_trials(n: int) -> list[float]:
    from navaid_plugins.speech import SpeechOutput

    latencies = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp:
            out_dir = Path(tmp)

            def ctx():
                return RunContext(out_dir=out_dir, mode="realtime")

            pipeline = Pipeline(
                sensor=PacedFrames(PacedFrames.Config(frames=60), ctx()),
                scene=[ApproachScene(ApproachScene.Config(), ctx())],
                outputs=[SpeechOutput(SpeechOutput.Config(wav_dir="wav"), ctx())],
            )
            Runner(pipeline, out_dir=out_dir, mode="realtime").run()
            records = map(json.loads, (out_dir / "speech.jsonl").read_text().splitlines())
            latencies += [r["end_to_end_ms"] for r in records if r["spoken"]]
    return latencies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5, help="trials per figure (default 5)")
    parser.add_argument("--json", action="store_true", help="print a last line of JSON")
    args = parser.parse_args()
    slip = slip_trials(args.trials)
    watchdog = watchdog_trials(args.trials)
    speech, burst = speech_trials(2 * args.trials)
    speech_run = speech_run_trials(args.trials)
    rows = [
        ("slip_to_passive_ms", slip, "≤ 100"),
        ("watchdog_latency_ms", watchdog, "≤ 250"),
        ("speech_latency_ms", speech, "≤ 300"),
        ("speech_latency_run_ms", speech_run, "≤ 300"),
    ]
    print(f"{'figure':<22}{'median':>10}{'min':>10}{'max':>10}{'n':>5}   bar")
    result = {}
    for name, values, bar in rows:
        med = statistics.median(values) if values else float("nan")
        lo, hi = (min(values), max(values)) if values else (float("nan"),) * 2
        print(f"{name:<22}{med:>10.1f}{lo:>10.1f}{hi:>10.1f}{len(values):>5}   {bar}")
        result[name] = {"median": med, "min": lo, "max": hi, "n": len(values), "values": values}
    print(f"{'burst_utterances':<22}{burst:>10d}{'':>25}   ≤ 3 (100 messages in 1 s)")
    result["burst_utterances"] = burst
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
