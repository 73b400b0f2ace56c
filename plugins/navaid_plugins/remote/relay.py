"""``navaid relay PROFILE --listen HOST:PORT``: the cane side of a split deployment.

Runs PROFILE's sensor and its outputs (the cane's hardware: rolling tip, speech); the estimators
and scene plugins run on the backend. Frames go to the backend, output states come back and are
emitted by the local outputs.

* ``--mode offline``: lock-step: each frame waits for its state (deterministic: the same trajectory
  as a local run).
* ``--mode realtime``: keep-last back-pressure: the sensor never waits; a slow link drops frames.

When the link drops, every output gets a state without guidance (the rolling tip goes passive) and
the relay waits for the backend to reconnect. ``--out DIR`` writes report.json with the link's
round-trip latency per frame (send → state back), p50/p95/max.
"""

from __future__ import annotations

import json
import logging
import socket
import sys
import threading
import time
from pathlib import Path

import click

from navaid.jsonable import decode_state_fields, to_jsonable
from navaid.report import LatencyRecorder
from navaid.scheduler import LatestSlot
from navaid.state import State

from .wire import PROTOCOL, Link, LinkClosed, encode_frame, parse_address

log = logging.getLogger("navaid.relay")


class Relay:
    """The relay's run: one listening socket, one backend at a time."""

    def __init__(self, pipeline, listen: str, mode: str, max_frames: int | None, compress: bool, accept_timeout_s: float):
        self.pipeline = pipeline
        self.host, self.port = parse_address(listen)
        self.mode = mode
        self.max_frames = max_frames
        self.compress = compress
        self.accept_timeout_s = accept_timeout_s
        self.latency = LatencyRecorder()
        self.frames_sent = 0
        self.states_received = 0
        self.link_losses = 0
        self.stop = threading.Event()
        self.server = socket.create_server((self.host, self.port), reuse_port=False)
        self.server.settimeout(0.2)
        self.link: Link | None = None
        self._frames: dict[int, object] = {}
        self._last_frame = None
        self.output_slots = [LatestSlot() for _ in pipeline.outputs]
        self.errors: list[str] = []

    # -- link ------------------------------------------------------------------------------
    def _accept(self, timeout_s: float) -> Link | None:
        deadline = time.monotonic() + timeout_s
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                sock, peer = self.server.accept()
            except TimeoutError:
                continue
            sock.settimeout(None)
            link = Link(sock, compress=self.compress)
            try:
                kind, payload = link.receive()
                hello = json.loads(payload) if kind == b"H" else {}
                if hello.get("protocol") != PROTOCOL:
                    raise LinkClosed(f"not a navaid backend (hello {hello})")
                link.send_json(b"H", {"protocol": PROTOCOL, "role": "relay", "provides": list(self.pipeline.sensor.provides)})
            except (LinkClosed, ValueError) as exc:
                log.warning("rejected a connection from %s: %s", peer, exc)
                link.close()
                continue
            log.info("backend connected from %s:%d", *peer[:2])
            return link
        return None

    def _link_lost(self, exc: Exception) -> None:
        self.link_losses += 1
        log.error("backend link lost (%s): outputs get no guidance (the cane goes passive); waiting for the backend", exc)
        if self._last_frame is not None:
            self._to_outputs(State(self._last_frame, time.perf_counter()))
        if self.link is not None:
            self.link.close()
        self.link = None

    # -- outputs ---------------------------------------------------------------------------
    def _to_outputs(self, state: State) -> None:
        if self.mode == "offline":
            for output in self.pipeline.outputs:
                self._emit(output, state)
        else:
            for slot in self.output_slots:
                slot.put(state)

    def _emit(self, output, state: State) -> None:
        try:
            output.emit(state)
        except Exception as exc:  # noqa: BLE001 - isolated and counted as in the core
            self.errors.append(f"{output.name}: {type(exc).__name__}: {exc}")
            log.error("%s failed: %s", output.name, exc)

    def _output_loop(self, output, slot: LatestSlot) -> None:
        while True:
            state = slot.take(0.1)
            if state is LatestSlot.END:
                return
            if state is not None:
                self._emit(output, state)

    def _state_from(self, payload: bytes) -> State | None:
        record = json.loads(payload)
        self.states_received += 1
        if record.get("sent_time") is not None:
            self.latency.add("link_round_trip", (time.time() - record["sent_time"]) * 1e3)
        frame = self._frames.get(record.get("frame"))
        if frame is None:
            return None
        state = State(frame, time.perf_counter())
        for name, value in decode_state_fields(record).items():
            state.set(name, value)
        return state

    # -- loops -----------------------------------------------------------------------------
    def _send(self, frame) -> None:
        self._frames[frame.index] = frame
        while len(self._frames) > 64:
            self._frames.pop(min(self._frames))
        self._last_frame = frame
        self.link.send(b"F", encode_frame(frame, time.time()))
        self.frames_sent += 1

    def run_offline(self) -> None:
        sensor = self.pipeline.sensor
        while not self.stop.is_set():
            if self.link is None:
                self.link = self._accept(self.accept_timeout_s)
                if self.link is None:
                    raise SystemExit("no backend connected")
            if self.max_frames is not None and self.frames_sent >= self.max_frames:
                break
            frame = sensor.read()
            if frame is None:
                break
            try:
                self._send(frame)
                kind, payload = self.link.receive()
                while kind != b"S":
                    kind, payload = self.link.receive()
            except LinkClosed as exc:
                self._link_lost(exc)
                raise SystemExit("the backend link dropped during a lock-step (offline) relay") from exc
            state = self._state_from(payload)
            if state is not None:
                self._to_outputs(state)
        self._end_stream()

    def _end_stream(self) -> None:
        """Tell the backend the sensor has ended."""
        if self.link is not None:
            try:
                self.link.send(b"E", b"")
            except LinkClosed:
                pass

    def _receiver(self, link: Link) -> None:
        try:
            while True:
                kind, payload = link.receive()
                if kind == b"S":
                    state = self._state_from(payload)
                    if state is not None:
                        self._to_outputs(state)
        except LinkClosed as exc:
            if not self.stop.is_set() and link is self.link:
                self._link_lost(exc)

    def run_realtime(self) -> None:
        sensor = self.pipeline.sensor
        threads = [threading.Thread(target=self._output_loop, args=(o, s), daemon=True) for o, s in zip(self.pipeline.outputs, self.output_slots)]
        for t in threads:
            t.start()
        frames = LatestSlot()

        def read_loop() -> None:
            n = 0
            while not self.stop.is_set() and (self.max_frames is None or n < self.max_frames):
                frame = sensor.read()
                if frame is None:
                    break
                n += 1
                frames.put(frame)
            frames.close()

        reader = threading.Thread(target=read_loop, daemon=True)
        reader.start()
        try:
            while not self.stop.is_set():
                if self.link is None:
                    self.link = self._accept(self.accept_timeout_s)
                    if self.link is None:
                        break
                    threading.Thread(target=self._receiver, args=(self.link,), daemon=True).start()
                item = frames.take(0.2)
                if item is None:
                    continue
                if item is LatestSlot.END:
                    break
                try:
                    self._send(item)
                except LinkClosed as exc:
                    self._link_lost(exc)
            if self.link is not None:
                self._end_stream()
                time.sleep(0.3)  # let the last states arrive
        finally:
            self.stop.set()
            for slot in self.output_slots:
                slot.close()
            for t in threads:
                t.join(timeout=10)

    def report(self) -> dict:
        return {
            "mode": self.mode,
            "frames_sent": self.frames_sent,
            "states_received": self.states_received,
            "link_losses": self.link_losses,
            "latency_ms": self.latency.summary(),
            "errors": self.errors,
        }

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
        self.server.close()


@click.command("relay")
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--listen", required=True, metavar="HOST:PORT", help="Address to accept the backend on (e.g. 0.0.0.0:7450).")
@click.option("--mode", type=click.Choice(["offline", "realtime"]), help="offline: lock-step, every frame; realtime: keep-last (default: the profile's run.mode).")
@click.option("--max-frames", type=click.IntRange(min=1), help="Stop after N frames.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), help="Write report.json (link latency) here.")
@click.option("--compress", is_flag=True, help="zstd-compress frames (slow links such as WiFi).")
@click.option("--accept-timeout", type=float, default=60.0, show_default=True, help="Seconds to wait for the backend to (re)connect.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override profile values.")
def relay_command(profile, listen, mode, max_frames, out_dir, compress, accept_timeout, sets):
    """Run PROFILE's sensor and outputs on the cane side; a backend with the `remote` sensor and
    output computes the rest."""
    from navaid.cli import build, load

    prof = load(profile, sets)
    if prof.estimators or prof.scene:
        log.warning("relay: the estimators and scene plugins of %s run on the backend, not here", profile)
    local = prof.model_copy(update={"estimators": [], "scene": []})
    pipeline = build(local, Path(out_dir) if out_dir else None, mode or prof.run.mode)
    try:
        relay = Relay(pipeline, listen, mode or prof.run.mode, max_frames, compress, accept_timeout)
    except (OSError, ValueError) as exc:
        click.echo(f"relay: cannot listen on {listen}: {exc}", err=True)
        sys.exit(2)
    print(f"LISTEN {relay.host}:{relay.server.getsockname()[1]}", flush=True)
    code = 0
    opened = []
    try:
        for plugin in pipeline.plugins():
            plugin.open()
            opened.append(plugin)
        if relay.mode == "offline":
            relay.run_offline()
        else:
            relay.run_realtime()
    except SystemExit as exc:
        click.echo(f"relay: {exc}", err=True)
        code = 1
    except Exception as exc:  # noqa: BLE001 - a sensor failure ends the relay cleanly
        click.echo(f"relay: {type(exc).__name__}: {exc}", err=True)
        code = 1
    finally:
        for plugin in reversed(opened):
            plugin.close()
        relay.close()
    report = relay.report()
    if out_dir:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "report.json").write_text(json.dumps(to_jsonable(report), indent=2) + "\n")
    rt = report["latency_ms"].get("link_round_trip")
    extra = f", round trip p50 {rt['p50']:.1f} ms p95 {rt['p95']:.1f} ms" if rt else ""
    click.echo(f"relay: {relay.frames_sent} frames sent, {relay.states_received} states back{extra}", err=True)
    sys.exit(code)
