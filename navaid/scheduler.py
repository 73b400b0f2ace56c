"""Runs a :class:`~navaid.pipeline.Pipeline`: offline (every frame, in order) or realtime.

Realtime: the sensor reads on its own thread into a keep-last-1 slot (a frame not taken before the
next one arrives is dropped and counted); each estimator and scene plugin is a pipeline stage on
its own thread: the first takes the latest frame, and each hands the state on to the next through
a one-place queue (so odometry works on frame k+1 while the scene plugins work on frame k, and no
frame is lost between stages); at most :data:`IN_FLIGHT` frames (``run.in_flight``) are between
the first stage and the outputs, so a frame never waits behind a queue of older ones (the first
stage takes the newest frame when there is room); each output has its own thread and keep-last-1
slot, so a slow output (speech) never slows a fast one (phosphenes). The same plugin code runs in both modes, and
every plugin is called from one thread only.

Faults: an estimator, scene or output plugin that raises is logged and counted and the run goes on;
a sensor that fails ends the run (exit status 1) after every output is flushed. A stop request
(SIGINT/SIGTERM through :meth:`Runner.stop`) ends the run cleanly.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .pipeline import Pipeline
from .plugin import Output, Plugin, SensorError
from .plugin_process import spawn_children
from .report import LatencyRecorder, RunWriter
from .state import Frame, State

__all__ = ["Runner", "RunResult", "LatestSlot"]

log = logging.getLogger("navaid")

_END = object()

#: realtime: frames at most between the first processing stage and the outputs, unless the
#: profile says otherwise (``run.in_flight``). Two let the estimators work on frame k+1 while the
#: scene plugins finish frame k; more overlap more stages (throughput) at the cost of latency.
IN_FLIGHT = 2


def _cpu_ms(plugin: Plugin, thread_time_before: float) -> float:
    """CPU time (ms) of the plugin call that began at ``thread_time_before`` on this thread, plus
    what it took in the plugin's own process when it runs in one (``run.processes``)."""
    return (time.thread_time() - thread_time_before) * 1e3 + getattr(plugin, "child_cpu_ms", 0.0)


class LatestSlot:
    """A keep-last-1 hand-over between two threads; ``dropped`` counts items overwritten before
    they were taken. After :meth:`close`, :meth:`take` returns what is left, then the end marker."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: Any = None
        self._full = False
        self._closed = False
        self.dropped = 0

    #: what :meth:`take` returns once the slot is closed and empty.
    END = _END

    def put(self, item: Any) -> None:
        with self._cond:
            if self._full:
                self.dropped += 1
            self._item, self._full = item, True
            self._cond.notify()

    def close(self) -> None:
        """No more items will come; wake the consumer."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def take(self, timeout: float = 0.1) -> Any:
        """The latest item; the end marker once closed and empty; None after ``timeout`` s."""
        with self._cond:
            if not self._full and not self._closed:
                self._cond.wait(timeout)
            if self._full:
                item, self._item, self._full = self._item, None, False
                return item
            return _END if self._closed else None


@dataclass
class RunResult:
    """What a run produced: the report dict (also in report.json) and the process exit status."""

    report: dict[str, Any]
    exit_code: int

    @property
    def frames(self) -> int:
        return int(self.report["frames"])


class Runner:
    """Runs one pipeline once. ``progress`` is called with (frames done, frames expected or None)
    after each processed frame (the CLI's progress bar)."""

    def __init__(
        self,
        pipeline: Pipeline,
        out_dir: Path | None = None,
        mode: str = "offline",
        max_frames: int | None = None,
        rate: float = 1.0,
        write_state: bool = True,
        progress: Callable[[int], None] | None = None,
    ):
        if mode not in ("offline", "realtime"):
            raise ValueError(f"mode must be offline or realtime, not {mode!r}")
        self.pipeline = pipeline
        self.mode = mode
        self.max_frames = max_frames
        self.rate = rate
        self.progress = progress
        self.stop_event = threading.Event()
        self.stop_requested = False
        self.latency = LatencyRecorder()
        #: CPU time (ms) of each plugin call on its own thread: the honest cost on a busy machine
        self.cpu = LatencyRecorder()
        self.writer = RunWriter(out_dir, write_state=write_state)
        self.errors: list[dict[str, Any]] = []
        self.error_counts: dict[str, int] = {}
        self._errors_lock = threading.Lock()
        self.frames = 0
        self.dropped = 0
        self.sensor_error: str | None = None
        self._t_first: float | None = None
        self._t_last: float | None = None
        self._feedback_fields: dict[str, Any] = {}
        self._feedback_lock = threading.Lock()
        for plugin in pipeline.plugins():
            plugin.context.stop_event = self.stop_event

    # -- control ---------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the run to end after the current frame (safe from a signal handler)."""
        self.stop_requested = True
        self.stop_event.set()

    # -- fault handling --------------------------------------------------------------------
    def _fault(self, plugin: Plugin, frame: int | None, exc: BaseException) -> None:
        label = self.pipeline.label(plugin)
        text = f"{type(exc).__name__}: {exc}"
        with self._errors_lock:
            self.error_counts[label] = self.error_counts.get(label, 0) + 1
            if len(self.errors) < 100:
                self.errors.append({"plugin": label, "frame": frame, "error": text})
        if self.error_counts[label] <= 3:
            log.error("%s failed on frame %s: %s", label, frame, text)
            log.debug("%s", "".join(traceback.format_exception(exc)))

    # -- stages ----------------------------------------------------------------------------
    def _process(self, state: State) -> None:
        """The outputs' feedback fields, then estimators and scene plugins in profile order."""
        self._apply_feedback(state)
        self._call((*self.pipeline.estimators, *self.pipeline.scene), state)

    def _apply_feedback(self, state: State) -> None:
        with self._feedback_lock:
            for name, value in self._feedback_fields.items():
                state.set(name, value)

    def _call(self, plugins, state: State) -> None:
        for plugin in plugins:
            label = self.pipeline.label(plugin)
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                result = plugin.process(state)
                if result:
                    self._store(plugin, state, result)
            except Exception as exc:  # noqa: BLE001 - isolated and counted
                self._fault(plugin, state.frame.index, exc)
            ms = (time.perf_counter() - t0) * 1e3
            state.timings_ms[label] = ms
            self.latency.add(label, ms)
            self.cpu.add(label, _cpu_ms(plugin, c0))

    def _store(self, plugin: Plugin, state: State, result: dict[str, Any]) -> None:
        for name, value in result.items():
            if name not in plugin.provides:
                raise RuntimeError(
                    f"{plugin.name} returned {name!r}, which it does not declare in `provides` "
                    f"({', '.join(plugin.provides) or 'nothing'})"
                )
            state.set(name, value)

    def _emit(self, output: Output, state: State, first: bool) -> None:
        label = self.pipeline.label(output)
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            result = output.emit(state)
            if result:
                for name in result:
                    if name not in output.provides:
                        raise RuntimeError(f"{output.name} returned undeclared field {name!r}")
                with self._feedback_lock:
                    self._feedback_fields.update(result)
        except Exception as exc:  # noqa: BLE001 - isolated and counted
            self._fault(output, state.frame.index, exc)
        t1 = time.perf_counter()
        self.latency.add(label, (t1 - t0) * 1e3)
        self.cpu.add(label, _cpu_ms(output, c0))
        self.latency.add(f"end_to_end:{label}", (t1 - state.t_received) * 1e3)
        if first:
            self.latency.add("end_to_end", (t1 - state.t_received) * 1e3)

    def _finish_frame(self, state: State) -> None:
        now = time.perf_counter()
        if self._t_first is None:
            self._t_first = now
        self._t_last = now
        self.frames += 1
        if not self.pipeline.outputs:
            self.latency.add("end_to_end", (now - state.t_received) * 1e3)
        self.writer.add_state(state)
        if self.pipeline.sensor.uses:
            try:
                self.pipeline.sensor.feedback(state)
            except Exception as exc:  # noqa: BLE001
                self._fault(self.pipeline.sensor, state.frame.index, exc)
        if self.progress is not None:
            self.progress(self.frames)

    def _read(self) -> Frame | None:
        sensor = self.pipeline.sensor
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            frame = sensor.read()
            if frame is not None:
                label = self.pipeline.label(sensor)
                self.latency.add(label, (time.perf_counter() - t0) * 1e3)
                self.cpu.add(label, (time.thread_time() - c0) * 1e3)
            return frame
        except SensorError as exc:
            self.sensor_error = str(exc)
        except Exception as exc:  # noqa: BLE001 - any sensor failure ends the run cleanly
            self.sensor_error = f"{type(exc).__name__}: {exc}"
            log.debug("%s", "".join(traceback.format_exception(exc)))
        return None

    def _enough(self) -> bool:
        return self.stop_event.is_set() or (
            self.max_frames is not None and self.frames >= self.max_frames
        )

    # -- loops -----------------------------------------------------------------------------
    def _run_offline(self) -> None:
        outputs = self.pipeline.outputs
        while not self._enough():
            t0 = time.perf_counter()
            frame = self._read()
            if frame is None:
                return
            state = State(frame, t0)
            self._process(state)
            for i, output in enumerate(outputs):
                self._emit(output, state, first=i == 0)
            self._finish_frame(state)

    def _sensor_loop(self, slot: LatestSlot) -> None:
        sensor = self.pipeline.sensor
        pace = not sensor.live
        t_start = None
        ts_start = None
        n = 0
        while not self.stop_event.is_set():
            if self.max_frames is not None and n >= self.max_frames:
                break
            frame = self._read()
            if frame is None:
                break
            if pace:
                if t_start is None:
                    t_start, ts_start = time.perf_counter(), frame.timestamp
                due = t_start + (frame.timestamp - ts_start) / self.rate
                while not self.stop_event.is_set():
                    delay = due - time.perf_counter()
                    if delay <= 0:
                        break
                    time.sleep(min(delay, 0.05))
            n += 1
            slot.put(State(frame, time.perf_counter()))
        slot.close()

    def _output_loop(self, output: Output, slot: LatestSlot, first: bool) -> None:
        while True:
            state = slot.take(0.1)
            if state is _END:
                return
            if state is not None:
                self._emit(output, state, first)

    def _stage_loop(self, plugins: tuple[Plugin, ...], take: Callable[[], Any], out: queue.Queue, first: bool) -> None:
        """One realtime pipeline stage: each state from ``take`` through ``plugins``, then on to
        ``out`` (waiting while the next stage is busy; the run drains every queue until all stages
        have ended, so the wait always ends). The first stage applies the outputs' feedback."""
        try:
            while True:
                state = take()
                if state is _END:
                    return
                if state is None:
                    continue
                if first:
                    self._apply_feedback(state)
                self._call(plugins, state)
                out.put(state)
        finally:
            out.put(_END)

    def _run_realtime(self) -> dict[str, int]:
        frames = LatestSlot()
        processing = (*self.pipeline.estimators, *self.pipeline.scene)
        stage_plugins = [(p,) for p in processing] or [()]
        queues: list[queue.Queue] = [queue.Queue(maxsize=1) for _ in stage_plugins]
        profile = self.pipeline.profile
        in_flight = threading.Semaphore(profile.run.in_flight if profile is not None else IN_FLIGHT)

        def take_newest() -> Any:
            """The newest frame once fewer than in_flight are being processed (None: try again)."""
            if not in_flight.acquire(timeout=0.1):
                return None
            state = frames.take(0.1)
            if state is None or state is _END:
                in_flight.release()
            return state

        takes: list[Callable[[], Any]] = [take_newest] + [q.get for q in queues[:-1]]
        out_slots = [LatestSlot() for _ in self.pipeline.outputs]
        sensor_thread = threading.Thread(target=self._sensor_loop, args=(frames,), name="navaid-sensor", daemon=True)
        stage_threads = [
            threading.Thread(
                target=self._stage_loop,
                args=(plugins, take, out, i == 0),
                name=f"navaid-stage-{self.pipeline.label(plugins[0]) if plugins else 'frames'}",
                daemon=True,
            )
            for i, (plugins, take, out) in enumerate(zip(stage_plugins, takes, queues))
        ]
        output_threads = [
            threading.Thread(
                target=self._output_loop,
                args=(output, slot, i == 0),
                name=f"navaid-output-{self.pipeline.label(output)}",
                daemon=True,
            )
            for i, (output, slot) in enumerate(zip(self.pipeline.outputs, out_slots))
        ]
        for t in (sensor_thread, *stage_threads, *output_threads):
            t.start()
        try:
            while True:
                state = queues[-1].get()
                if state is _END:
                    break
                in_flight.release()
                if self._enough():  # processed after a stop request: not counted
                    continue
                for slot in out_slots:
                    slot.put(state)
                self._finish_frame(state)
                if self._enough():
                    self.stop_event.set()
        finally:
            self.stop_event.set()
            sensor_thread.join(timeout=5.0)
            frames.close()
            while any(t.is_alive() for t in stage_threads):  # let every stage end (one may be mid-frame)
                for q in queues:
                    try:
                        q.get_nowait()
                    except queue.Empty:
                        pass
                time.sleep(0.005)
            for slot in out_slots:
                slot.close()
            for t in output_threads:
                t.join(timeout=30.0)
        self.dropped = frames.dropped
        return {self.pipeline.label(o): s.dropped for o, s in zip(self.pipeline.outputs, out_slots)}

    # -- the run ---------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Open every plugin, run until the sensor ends, a stop or ``max_frames``, then finish,
        close (flush) every plugin and write the run's files."""
        pipeline = self.pipeline
        opened: list[Plugin] = []
        dropped_outputs: dict[str, int] = {}
        t_wall = time.time()
        try:
            spawn_children(pipeline.plugins())  # plugins in child processes start in parallel
            for plugin in pipeline.plugins():
                try:
                    plugin.open()
                except SensorError as exc:
                    self.sensor_error = str(exc)
                    break
                except Exception as exc:  # noqa: BLE001
                    if plugin is pipeline.sensor:
                        self.sensor_error = f"{type(exc).__name__}: {exc}"
                        break
                    raise
                opened.append(plugin)
            if self.sensor_error is None:
                if self.mode == "offline":
                    self._run_offline()
                else:
                    dropped_outputs = self._run_realtime()
        finally:
            poses_override: dict[int, Any] = {}
            sections: dict[str, dict[str, Any]] = {}
            for plugin in opened:
                label = pipeline.label(plugin)
                try:
                    extra = plugin.finish() or {}
                except Exception as exc:  # noqa: BLE001
                    self._fault(plugin, None, exc)
                    extra = {}
                extra = dict(extra)
                if "poses" in extra:
                    poses_override.update(extra.pop("poses"))
                sections[label] = {**plugin.context.report, **extra}
            for plugin in reversed(list(pipeline.plugins())):
                try:
                    plugin.close()
                except Exception as exc:  # noqa: BLE001 - closing must reach every plugin
                    self._fault(plugin, None, exc)
        if self.sensor_error:
            # the report carries it and the CLI prints it once; the log has it only when verbose
            log.debug("sensor %s failed: %s", pipeline.label(pipeline.sensor), self.sensor_error)
        report = self._report(t_wall, sections, dropped_outputs)
        self.writer.close(report, poses_override)
        return RunResult(report=report, exit_code=1 if self.sensor_error else 0)

    def _report(self, t_wall: float, sections: dict, dropped_outputs: dict[str, int]) -> dict[str, Any]:
        span = (self._t_last - self._t_first) if self._t_first is not None else 0.0
        fps = (self.frames - 1) / span if self.frames > 1 and span > 0 else None
        sensor_stats = dict(self.pipeline.sensor.stats())
        profile = self.pipeline.profile
        return {
            "profile": profile.name if profile is not None else None,
            "profile_file": profile.source if profile is not None else None,
            "mode": self.mode,
            "started": t_wall,
            "frames": self.frames,
            "dropped": self.dropped,
            "dropped_by_output": dropped_outputs,
            "fps": fps,
            "wall_s": time.time() - t_wall,
            "latency_ms": self.latency.summary(),
            "cpu_ms": self.cpu.summary(),
            "errors": self.errors,
            "error_counts": self.error_counts,
            "sensor_error": self.sensor_error,
            "stopped": self.stop_requested,
            "sensor": sensor_stats,
            "plugins": sections,
        }

