"""Records the Dummy device into an .oni file with OpenNI2's Recorder (``record_oni``), then
plays the file back through the ``openni2`` sensor; prints one JSON line. Run in a subprocess by
test_openni2.py (with a timeout: OpenNI2's runtime has hung a test process in rare runs).

    python oni_round_trip.py OUT.oni FRAMES TIMEOUT_S [raw]

``raw``: keep the Recorder's file as it is (no xnCropping records added).

JSON: ``recorded`` (frames read while recording), ``added`` (xnCropping records added),
``bytes`` (file size), ``file_frames`` (depth frames the file holds, as its player reports),
``played`` (frames played back), ``missed`` (depth frames the player delivered that
the sensor did not read), ``offset_us`` (device timestamp of the
live frame equal to the first played frame, minus that frame's timestamp: OpenNI2's Recorder
stores timestamps relative to its first frame), ``matched`` (played frames whose timestamp +
offset is a live frame's), ``live_in_span`` (live frames within the played span: the Recorder
records every frame the device delivers, also those the live reader skipped), ``bit_exact`` (every matched depth equal to the live one),
``steps_us`` (the distinct differences between consecutive played timestamps), ``color_frames``
(played frames with a non-black colour image), ``error`` (the SensorError text, or "")."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from navaid import Frame, RunContext, SensorError
from navaid_plugins.openni2 import OpenNI2Config, OpenNI2Sensor, record_oni


def millimetres(frame: Frame) -> np.ndarray:
    return np.round(frame.depth * 1000).astype(np.uint16)


def record(path: Path, n: int, raw: bool) -> tuple[dict[int, np.ndarray], int]:
    """Record ``n`` Dummy frames; ({device µs: depth mm} of the frames read live, records added)."""
    live: dict[int, np.ndarray] = {}

    def keep(frame: Frame) -> None:
        live[round(frame.timestamp * 1e6)] = millimetres(frame)

    added = record_oni("Dummy", path, n, width=320, height=240, on_frame=keep, add_cropping=not raw)
    return live, added


def play(path: Path, live: dict[int, np.ndarray], timeout_s: float) -> dict:
    player = OpenNI2Sensor(OpenNI2Config(uri=str(path), timeout_s=timeout_s), RunContext(mode="offline"))
    frames, error, file_frames = [], "", None
    try:
        player.open()
        file_frames = player.expected_frames()
        while (frame := player.read()) is not None:
            frames.append(frame)
    except SensorError as exc:
        error = str(exc)
    finally:
        player.close()
    missed = player.stats()["missed_frames"]
    stamps = [round(f.timestamp * 1e6) for f in frames]
    offset = None
    if frames:
        first = millimetres(frames[0])
        equal = [t for t, mm in live.items() if np.array_equal(mm, first)]
        offset = equal[0] - stamps[0] if len(equal) == 1 else None
    matched = exact = 0
    for frame, t in zip(frames, stamps):
        mm = live.get(t + offset) if offset is not None else None
        if mm is not None:
            matched += 1
            exact += bool(np.array_equal(millimetres(frame), mm))
    span = [t for t in live if offset is not None and offset <= t <= offset + stamps[-1]]
    return {
        "file_frames": file_frames,
        "live_in_span": len(span),
        "played": len(frames),
        "missed": missed,
        "offset_us": offset,
        "matched": matched,
        "bit_exact": matched > 0 and exact == matched,
        "steps_us": sorted(set(np.diff(stamps).tolist())),
        "color_frames": sum(int(f.color is not None and f.color.any()) for f in frames),
        "error": error,
    }


def main() -> None:
    path, n, timeout_s = Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    raw = sys.argv[4:] == ["raw"]
    live, added = record(path, n, raw)
    result = {"recorded": len(live), "added": added, "bytes": path.stat().st_size, **play(path, live, timeout_s)}
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
