"""Per-stage timing of the sim's frames: wall-clock and process CPU milliseconds per named stage
(ray generation, Open3D ray casting, shading, noise, truth, IMU), for ``benchmarks/sim.py`` and
the sensor's report.

A stage's CPU time is the process's CPU time (all threads) between two laps: right for the
stages that run on helper threads (Open3D's ray casting, the shading bands) while the caller
waits, but it also counts other threads of the process that run meanwhile (other plugins in a
pipeline run), so the benchmark times the sensor alone.
"""

from __future__ import annotations

import time

__all__ = ["StageClock", "NO_CLOCK"]


class StageClock:
    """Accumulates wall and CPU milliseconds per stage between :meth:`start` and the
    :meth:`lap` calls of one frame; :attr:`wall_ms` and :attr:`cpu_ms` map stage → ms."""

    def __init__(self) -> None:
        self.wall_ms: dict[str, float] = {}
        self.cpu_ms: dict[str, float] = {}
        self._wall = self._cpu = 0.0

    def start(self) -> None:
        """Forget the previous frame's stages and start timing."""
        self.wall_ms, self.cpu_ms = {}, {}
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def lap(self, stage: str) -> None:
        """Add the time since the previous lap (or :meth:`start`) to ``stage``."""
        wall, cpu = time.perf_counter(), time.process_time()
        self.wall_ms[stage] = self.wall_ms.get(stage, 0.0) + (wall - self._wall) * 1e3
        self.cpu_ms[stage] = self.cpu_ms.get(stage, 0.0) + (cpu - self._cpu) * 1e3
        self._wall, self._cpu = wall, cpu


class _NoClock(StageClock):
    """A clock that times nothing (the default of the render functions)."""

    def start(self) -> None:
        pass

    def lap(self, stage: str) -> None:
        pass


#: Times nothing.
NO_CLOCK = _NoClock()
