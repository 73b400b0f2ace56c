"""Plugins run in child processes (``run: {processes: [NAME, ...]}``).

Python code holds the interpreter lock, so in a realtime run a plugin that spends its time in
Python (a renderer, a recogniser's feature loops) slows every other stage thread, even on an idle
core. Run in its own process it competes only for the cores: the pipeline hands it each state
(pickled through a pipe: about 1.5 ms for a 640×480 RGB-D frame with the sim's truth, 0.5 ms for
a 176×144 ToF frame) and gets back the fields it provides.

A proxy stands in for the plugin in the pipeline: it has the plugin's name, kind, fields and
``live`` flag (from an instance built, never opened, in this process), starts the child in
:meth:`spawn` (the core spawns every child before opening any plugin, so they start in parallel)
and waits for it in ``open``. The child builds its own instance from the plugin's class and
config, opens it and answers requests in order:

* ``process`` / ``emit`` (a :class:`~navaid.state.State`) → the fields the plugin returns and the
  CPU time the call took in the child (reported in report.json's ``cpu_ms``, plus the hand-over's
  cost in this process). Each frame is pickled once for all children; its ``truth`` (the
  simulator's ground truth, a few MB a frame) goes only to plugins that declare ``truth`` in
  ``needs`` or ``uses``;
* ``read`` (sensors) → the next frame or the end of the stream. A sensor that ``uses`` no state
  fields has its next frame read while the parent works on the current one (one frame ahead); one
  that uses fields (``sim``'s follow-guidance walker) reads on request, after the feedback of the
  frames before it;
* ``feedback`` (sensors) → the ``uses`` fields of a processed state, given to its ``feedback``;
* ``finish`` → its result and the plugin's report section; ``stats``; ``close`` → the child ends.

Faults keep their meaning: an exception raised by the plugin in the child is raised again here
(its own type and message when it can be pickled), so the core counts it as in one process; a
:class:`~navaid.plugin.SensorError` ends the run as for any sensor; a child that dies (a crash, a
kill) is reported as "the NAME process ended unexpectedly (exit code N)": for the sensor that ends
the run cleanly, for another plugin every later frame counts it as a fault of that plugin.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import multiprocessing.connection
import pickle
import threading
import time
import traceback
from typing import Any, Mapping

from .plugin import Estimator, Output, Plugin, RunContext, Scene, Sensor, SensorError
from .state import STATE_FIELDS, Frame, State

__all__ = ["process_proxy", "spawn_children", "PluginProcessEnded", "ProcessSensor", "ProcessEstimator", "ProcessScene", "ProcessOutput"]

#: seconds to wait for a child's answer to ``open``/``finish``/``stats``/``close``
CONTROL_TIMEOUT_S = 120.0


class PluginProcessEnded(RuntimeError):
    """The child process of a (non-sensor) plugin is gone; every later call raises it."""


class _Handed:
    """A state as a child gets it: its frame pickled (``frame_bytes``, made once per frame and
    shared by every child, see :class:`_FrameBytes`) and the given fields (small, pickled per
    hand-over)."""

    def __init__(self, frame_bytes: bytes, fields: Mapping[str, Any], extra: Mapping[str, Any], t_received: float):
        self.frame_bytes, self.fields, self.extra, self.t_received = frame_bytes, dict(fields), dict(extra), t_received

    @classmethod
    def of(cls, state: State, frame_bytes: bytes) -> _Handed:
        """Every field provided so far."""
        fields = {name: getattr(state, name) for name in STATE_FIELDS if getattr(state, name) is not None}
        return cls(frame_bytes, fields, state.extra, state.t_received)

    @classmethod
    def fed_back(cls, state: State, names: tuple[str, ...]) -> _Handed:
        """The ``names`` fields (a sensor's ``uses``) on an image-less copy of the frame, for
        the sensor's ``feedback``."""
        f = state.frame
        bare = pickle.dumps(Frame(index=f.index, timestamp=f.timestamp, intrinsics=f.intrinsics))
        return cls(bare, {name: state.get(name) for name in names}, {}, state.t_received)

    def state(self) -> State:
        state = State(pickle.loads(self.frame_bytes), self.t_received)
        for name, value in self.fields.items():
            state.set(name, value)
        state.extra.update(self.extra)
        return state


class _FrameBytes:
    """The pickled frame of each state in flight, made once however many children get it: with
    its ``truth`` (for plugins that declare the field) or without (the simulator's truth is a few
    MB a frame and only plugins that declare it read it)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cache: dict[tuple[int, bool], tuple[Frame, bytes]] = {}

    def get(self, frame: Frame, with_truth: bool) -> bytes:
        key = (id(frame), with_truth)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None and hit[0] is frame:
                return hit[1]
        shipped = frame if with_truth or frame.truth is None else dataclasses.replace(frame, truth=None)
        data = pickle.dumps(shipped, protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            self._cache[key] = (frame, data)
            while len(self._cache) > _FRAMES_KEPT:
                self._cache.pop(next(iter(self._cache)))
        return data


#: pickled frames kept (a few frames are in flight at once in a realtime run)
_FRAMES_KEPT = 8
_FRAME_BYTES = _FrameBytes()


# -- the child ----------------------------------------------------------------------------------
def _child(conn: multiprocessing.connection.Connection, plugin_cls: type, config: Any, context: dict) -> None:
    """The child process: build, open and serve the plugin until ``close`` or the pipe closes."""
    try:
        plugin = plugin_cls(config, RunContext(**context))
        plugin.open()
    except BaseException as exc:  # noqa: BLE001 - told to the parent
        conn.send(("error", _describe(exc)))
        conn.close()
        return
    conn.send(("ok", None))
    try:
        _serve(conn, plugin)
    finally:
        plugin.close()
        conn.close()


def _serve(conn: multiprocessing.connection.Connection, plugin: Plugin) -> None:
    read_ahead = isinstance(plugin, Sensor) and not plugin.uses
    ahead: tuple | None = None
    ended = False

    def read_one() -> tuple:
        nonlocal ended
        try:
            frame = plugin.read()
        except BaseException as exc:  # noqa: BLE001
            ended = True
            return ("error", _describe(exc))
        if frame is None:
            ended = True
            return ("end", None)
        return ("ok", frame)

    while True:
        if read_ahead and ahead is None and not ended:
            ahead = read_one()
        try:
            request, payload = conn.recv()
        except EOFError:
            return
        if request == "read":
            answer = ahead if ahead is not None else (read_one() if not ended else ("end", None))
            ahead = None
            conn.send(answer)
        elif request in ("process", "emit", "feedback"):
            c0 = time.thread_time()
            try:
                state = payload.state()
                result = plugin.feedback(state) if request == "feedback" else getattr(plugin, request)(state)
                conn.send(("ok", (dict(result) if result else None, (time.thread_time() - c0) * 1e3)))
            except Exception as exc:  # noqa: BLE001 - raised again in the parent, which counts it
                conn.send(("fault", _picklable(exc)))
        elif request == "finish":
            try:
                conn.send(("ok", (dict(plugin.finish() or {}), dict(plugin.context.report))))
            except Exception as exc:  # noqa: BLE001
                conn.send(("fault", _picklable(exc)))
        elif request == "stats":
            conn.send(("ok", dict(plugin.stats())))
        elif request == "close":
            stats = dict(plugin.stats()) if isinstance(plugin, Sensor) else {}
            plugin.close()
            conn.send(("ok", stats))
            return


def _describe(exc: BaseException) -> tuple[bool, str, str]:
    """(is a SensorError, message, traceback) of an exception that ends the child."""
    if isinstance(exc, SensorError):
        return True, str(exc), ""
    return False, f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc))


def _picklable(exc: Exception) -> Exception:
    """``exc`` itself when it survives pickling, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:  # noqa: BLE001
        return RuntimeError(f"{type(exc).__name__}: {exc}")


# -- the parent ---------------------------------------------------------------------------------
class _Child:
    """The parent's end of one plugin's child process."""

    def __init__(self, inner: Plugin):
        self.inner = inner
        self.name = inner.name
        self.process: multiprocessing.process.BaseProcess | None = None
        self.conn: multiprocessing.connection.Connection | None = None
        self.lock = threading.Lock()
        self.gone = False

    def spawn(self) -> None:
        if self.process is not None:
            return
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        c = self.inner.context
        context = {"out_dir": c.out_dir, "mode": c.mode, "profile": c.profile}
        self.process = ctx.Process(
            target=_child,
            args=(child, type(self.inner), self._plain_config(), context),
            name=f"navaid-{self.name}",
            daemon=True,
        )
        self.process.start()
        child.close()
        self.conn = parent

    def _plain_config(self) -> Any:
        """The config as an instance of the plugin's own ``Config`` (a profile's config class is
        made at load time and cannot be pickled by reference)."""
        own = type(self.inner).Config
        config = self.inner.config
        if type(config) is own:
            return config
        return own.model_validate(config.model_dump(include=set(own.model_fields)))

    def call(self, request: str, payload: Any = None, timeout: float | None = None) -> Any:
        """Send a request and return the child's answer (None for the end of a stream)."""
        with self.lock:
            if self.gone:
                raise self.died()
            try:
                if request != "open":
                    self.conn.send((request, payload))
                if timeout is not None and not self.conn.poll(timeout):
                    raise SensorError(f"the {self.name} process did not answer {request!r} within {timeout:.0f} s")
                kind, answer = self.conn.recv()
            except (EOFError, OSError, ConnectionError, ValueError):
                raise self.died() from None
        if kind == "fault":
            raise answer
        if kind == "error":
            self.gone = True
            is_sensor_error, message, trace = answer
            if is_sensor_error:
                raise SensorError(message)
            raise SensorError(f"the {self.name} plugin failed in its process: {message}\n{trace}".rstrip())
        return answer if kind == "ok" else None

    def died(self) -> RuntimeError:
        """The error for a child that died (crashed, killed) under the run: a SensorError for
        the sensor (the run ends), a :class:`PluginProcessEnded` for any other plugin (a fault)."""
        self.gone = True
        self.process.join(timeout=1.0)
        code = self.process.exitcode
        message = f"the {self.name} process ended unexpectedly" + (f" (exit code {code})" if code is not None else "")
        return SensorError(message) if isinstance(self.inner, Sensor) else PluginProcessEnded(message)

    def alive(self) -> bool:
        return self.process is not None and not self.gone and self.process.is_alive()

    def close(self) -> Any:
        if self.process is None:
            return None
        answer = None
        try:
            if self.alive():
                answer = self.call("close", timeout=CONTROL_TIMEOUT_S)
        except RuntimeError:  # SensorError, PluginProcessEnded: nothing left to close
            pass
        finally:
            self.conn.close()
            self.process.join(timeout=5.0)
            if self.process.is_alive():
                self.process.terminate()
                self.process.join(timeout=5.0)
        return answer


class _Proxy:
    """What the proxies of every kind share: the child, its start, finish and close."""

    inner: Plugin
    _child: _Child
    #: CPU time (ms) of the last call in the child, added to this thread's in report.json
    child_cpu_ms: float = 0.0

    def __init__(self, inner: Plugin):
        Plugin.__init__(self, inner.config, inner.context)
        self.inner = inner
        self.name = inner.name
        self.needs, self.uses, self.provides = tuple(inner.needs), tuple(inner.uses), tuple(inner.provides)
        self._child = _Child(inner)

    def spawn(self) -> None:
        """Start the child process (it builds and opens the plugin); :meth:`open` waits for it."""
        self._child.spawn()

    def open(self) -> None:
        self.spawn()
        self._child.call("open", timeout=CONTROL_TIMEOUT_S)

    def _call(self, request: str, payload: Any) -> Mapping[str, Any] | None:
        self.child_cpu_ms = 0.0
        result, self.child_cpu_ms = self._child.call(request, payload)
        return result

    def _hand(self, state: State) -> _Handed:
        wants_truth = "truth" in self.needs or "truth" in self.uses
        return _Handed.of(state, _FRAME_BYTES.get(state.frame, wants_truth))

    def finish(self) -> Mapping[str, Any] | None:
        if not self._child.alive():
            return None
        extra, report = self._child.call("finish", timeout=CONTROL_TIMEOUT_S)
        self.context.report.update(report)
        return extra

    def _close(self) -> None:
        self._child.close()


class ProcessEstimator(_Proxy, Estimator):
    """An estimator plugin run in a child process."""

    def process(self, state: State) -> Mapping[str, Any] | None:
        return self._call("process", self._hand(state))


class ProcessScene(_Proxy, Scene):
    """A scene plugin run in a child process."""

    process = ProcessEstimator.process


class ProcessOutput(_Proxy, Output):
    """An output plugin run in a child process."""

    def emit(self, state: State) -> Mapping[str, Any] | None:
        return self._call("emit", self._hand(state))


class ProcessSensor(_Proxy, Sensor):
    """A sensor plugin run in a child process; its frame count comes from the unopened instance,
    its stats from the child at the end of the run."""

    def __init__(self, inner: Sensor):
        super().__init__(inner)
        self.live = inner.live
        self._stats: dict[str, Any] = {}
        self._ended = False

    def expected_frames(self) -> int | None:
        return self.inner.expected_frames()

    def read(self) -> Frame | None:
        if self._ended:
            return None
        try:
            frame = self._child.call("read")
        except SensorError:
            self._ended = True
            raise
        if frame is None:
            self._ended = True
        return frame

    def feedback(self, state: State) -> None:
        if not self._ended:
            self._call("feedback", _Handed.fed_back(state, self.uses))

    def finish(self) -> Mapping[str, Any] | None:
        extra = super().finish()
        if self._child.alive():
            self._stats = self._child.call("stats", timeout=CONTROL_TIMEOUT_S)
        return extra

    def stats(self) -> Mapping[str, Any]:
        return self._stats

    def _close(self) -> None:
        self._stats = self._child.close() or self._stats


_PROXIES: dict[str, type] = {
    "sensor": ProcessSensor,
    "estimator": ProcessEstimator,
    "scene": ProcessScene,
    "output": ProcessOutput,
}


def process_proxy(plugin: Plugin) -> Plugin:
    """The proxy that runs ``plugin`` (built, not opened) in a child process."""
    return _PROXIES[plugin.kind](plugin)


def spawn_children(plugins) -> None:
    """Start the child process of every proxy among ``plugins`` (so that they start in parallel)."""
    for plugin in plugins:
        if isinstance(plugin, _Proxy):
            plugin.spawn()
