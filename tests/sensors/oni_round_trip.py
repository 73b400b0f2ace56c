"""Records the Dummy device with OpenNI2's Recorder, then plays the .oni back through the
``openni2`` sensor; prints one JSON line. Run in a subprocess by test_openni2.py (with a timeout:
OpenNI2's runtime has hung a test process in rare runs).

    python oni_round_trip.py OUT.oni FRAMES TIMEOUT_S

JSON: ``recorded`` (frames read while recording), ``bytes`` (file size), ``played`` (frames played
back), ``matched`` (played frames whose device timestamp was seen live), ``bit_exact`` (every
matched depth equal to the live one), ``in_order`` (timestamps sorted), ``error`` (the
SensorError text, or "")."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from openni import openni2

from navaid import RunContext, SensorError
from navaid_plugins.openni2 import OpenNI2Config, OpenNI2Sensor


def record_dummy(path: Path, n: int) -> dict[int, np.ndarray]:
    """Record ``n`` frames from the Dummy device; {device µs: depth mm} of the frames read live."""
    sensor = OpenNI2Sensor(OpenNI2Config(uri="Dummy", width=320, height=240), RunContext())
    sensor.open()
    recorder = openni2.Recorder(str(path).encode())
    recorder.attach(sensor._depth)
    recorder.attach(sensor._color)
    recorder.start()
    try:
        seen = {}
        for _ in range(n):
            frame = sensor.read()
            seen[round(frame.timestamp * 1e6)] = np.round(frame.depth * 1000).astype(np.uint16)
    finally:
        recorder.stop()
        recorder.close()
        sensor.close()
    return seen


def play(path: Path, live: dict[int, np.ndarray], timeout_s: float) -> dict:
    player = OpenNI2Sensor(OpenNI2Config(uri=str(path), timeout_s=timeout_s), RunContext(mode="offline"))
    frames, error = [], ""
    try:
        player.open()
        while (frame := player.read()) is not None:
            frames.append(frame)
    except SensorError as exc:
        error = str(exc)
    finally:
        player.close()
    stamps = [f.timestamp for f in frames]
    matched = exact = 0
    for frame in frames:
        mm = live.get(round(frame.timestamp * 1e6))
        if mm is not None:
            matched += 1
            exact += bool(np.array_equal(np.round(frame.depth * 1000).astype(np.uint16), mm))
    return {
        "played": len(frames),
        "matched": matched,
        "bit_exact": matched > 0 and exact == matched,
        "in_order": stamps == sorted(stamps),
        "error": error,
    }


def main() -> None:
    path, n, timeout_s = Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    live = record_dummy(path, n)
    result = {"recorded": len(live), "bytes": path.stat().st_size, **play(path, live, timeout_s)}
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
