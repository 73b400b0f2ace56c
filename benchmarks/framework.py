"""Framework overhead: frames/s through a no-op estimator and output on frames held in memory
(offline), and in realtime whether a 200 ms/frame output slows a fast output beside it.

    .venv/bin/python benchmarks/framework.py [--frames N] [--repeats R] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from navaid.pipeline import Pipeline  # noqa: E402
from navaid.profile import profile_from_dict  # noqa: E402
from navaid.registry import Registry  # noqa: E402
from navaid.scheduler import Runner  # noqa: E402
from tests.core import memory_plugins  # noqa: E402


def _run(registry, data, mode="offline", out=None):
    prof = profile_from_dict({"name": "bench", **data}, registry)
    pipeline = Pipeline.build(prof, registry, out_dir=out)
    return Runner(pipeline, mode=mode, out_dir=out, write_state=out is not None).run(), pipeline


def _rate(times):
    return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=20000, help="frames per offline run")
    parser.add_argument("--repeats", type=int, default=5, help="offline runs (median reported)")
    parser.add_argument("--json", action="store_true", help="print a JSON line last")
    args = parser.parse_args()
    registry = Registry.from_modules(memory_plugins)

    offline = {"sensor": {"plugin": "memory", "frames": args.frames}, "estimators": [{"plugin": "null-estimator"}], "outputs": [{"plugin": "counting-output"}]}
    fps = [_run(registry, offline)[0].report["fps"] for _ in range(args.repeats)]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        fps_files = _run(registry, offline, out=Path(tmp))[0].report["fps"]

    rate_hz = 200.0
    n = 600
    alone = {"sensor": {"plugin": "memory", "frames": n, "period": 1 / rate_hz}, "outputs": [{"plugin": "counting-output"}]}
    beside = {**alone, "outputs": [{"plugin": "counting-output"}, {"plugin": "counting-output", "seconds": 0.2}]}
    _, p_alone = _run(registry, alone, mode="realtime")
    _, p_beside = _run(registry, beside, mode="realtime")
    fast_alone = _rate(p_alone.outputs[0].times)
    fast_beside = _rate(p_beside.outputs[0].times)
    slow = _rate(p_beside.outputs[1].times)

    rows = [
        ("offline fps, no files (median of %d)" % args.repeats, statistics.median(fps)),
        ("offline fps, writing state.jsonl + trajectory", fps_files),
        (f"realtime fast output alone (Hz, sensor {rate_hz:.0f} Hz)", fast_alone),
        ("realtime fast output beside a 200 ms output (Hz)", fast_beside),
        ("realtime 200 ms output (Hz)", slow),
        ("fast beside / fast alone", fast_beside / fast_alone),
    ]
    for label, value in rows:
        print(f"{label:<52} {value:10.1f}" if value > 10 else f"{label:<52} {value:10.3f}")
    if args.json:
        print(json.dumps({
            "offline_fps_median": statistics.median(fps),
            "offline_fps_with_files": fps_files,
            "realtime_fast_alone_hz": fast_alone,
            "realtime_fast_beside_slow_hz": fast_beside,
            "realtime_slow_hz": slow,
        }))


if __name__ == "__main__":
    main()
