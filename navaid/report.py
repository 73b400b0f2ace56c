"""The files every run writes into ``--out DIR``.

* ``report.json``: profile, mode, frames, dropped, fps, latency_ms (wall time per plugin call,
  the sensor's read included, and end_to_end from frame received to output done, each
  p50/p95/max), cpu_ms (CPU time of each plugin call on its own thread), errors, and each
  plugin's own section.
* ``state.jsonl``: one JSON object per processed frame with every non-image state field.
* ``trajectory.tum``: the estimated ``pose`` per frame (TUM format), when a pose was provided.
* ``groundtruth.tum``: the sensor's ``ground_truth_pose`` per frame, when it provided one.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np

from .jsonable import to_jsonable
from .state import STATE_FIELDS, State
from .tum import write_trajectory

__all__ = ["LatencyRecorder", "RunWriter", "state_record"]


class LatencyRecorder:
    """Collects latencies (ms) per key; thread-safe."""

    def __init__(self) -> None:
        self._values: dict[str, list[float]] = {}
        self._lock = threading.Lock()

    def add(self, key: str, ms: float) -> None:
        with self._lock:
            self._values.setdefault(key, []).append(ms)

    def summary(self) -> dict[str, dict[str, float]]:
        """{key: {"p50", "p95", "max", "n"}} in milliseconds."""
        with self._lock:
            items = {k: np.asarray(v) for k, v in self._values.items()}
        return {
            k: {
                "p50": float(np.percentile(v, 50)),
                "p95": float(np.percentile(v, 95)),
                "max": float(v.max()),
                "n": int(v.size),
            }
            for k, v in items.items()
            if v.size
        }


def state_record(state: State) -> dict[str, Any]:
    """The JSON object for one state: frame number, timestamps and every provided field."""
    record: dict[str, Any] = {"frame": state.frame.index, "timestamp": state.frame.timestamp}
    for name in STATE_FIELDS:
        value = getattr(state, name)
        if value is not None:
            record[name] = to_jsonable(value)
    for name, value in state.extra.items():
        record[name] = to_jsonable(value)
    if state.frame.ground_truth_pose is not None:
        record["ground_truth_pose"] = to_jsonable(state.frame.ground_truth_pose)
    record["timings_ms"] = {k: round(v, 3) for k, v in state.timings_ms.items()}
    return record


class RunWriter:
    """Streams state.jsonl and collects poses while a run goes; writes the rest at the end.
    With ``out_dir`` None nothing is written (benchmarks, tests)."""

    def __init__(self, out_dir: Path | None, write_state: bool = True):
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self._state_file = None
        self.stamps: list[float] = []
        self.poses: dict[int, np.ndarray] = {}
        self.pose_stamps: dict[int, float] = {}
        self.gt: list[tuple[float, np.ndarray]] = []
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if write_state:
                self._state_file = open(self.out_dir / "state.jsonl", "w", encoding="utf-8")

    def add_state(self, state: State) -> None:
        if state.pose is not None:
            self.poses[state.frame.index] = np.asarray(state.pose, dtype=np.float64)
            self.pose_stamps[state.frame.index] = state.frame.timestamp
        if state.frame.ground_truth_pose is not None:
            self.gt.append((state.frame.timestamp, np.asarray(state.frame.ground_truth_pose)))
        if self._state_file is not None:
            self._state_file.write(json.dumps(state_record(state), separators=(",", ":")) + "\n")

    def close(self, report: dict[str, Any], poses_override: dict[int, np.ndarray] | None = None) -> None:
        """Write report.json, trajectory.tum and groundtruth.tum; close state.jsonl."""
        if self._state_file is not None:
            self._state_file.close()
            self._state_file = None
        if self.out_dir is None:
            return
        poses = dict(self.poses)
        for index, T in (poses_override or {}).items():
            if index in self.pose_stamps:
                poses[index] = np.asarray(T, dtype=np.float64)
        if poses:
            order = sorted(poses)
            write_trajectory(
                self.out_dir / "trajectory.tum",
                [self.pose_stamps[i] for i in order],
                [poses[i] for i in order],
            )
        if self.gt:
            write_trajectory(self.out_dir / "groundtruth.tum", [t for t, _ in self.gt], [T for _, T in self.gt])
        (self.out_dir / "report.json").write_text(json.dumps(to_jsonable(report), indent=2) + "\n")
