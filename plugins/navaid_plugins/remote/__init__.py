"""Split deployment (the CRC's on-cane computer + backend): sensor ``remote`` and output ``remote``.

The cane side runs ``navaid relay PROFILE --listen HOST:PORT``: the profile's sensor and its
hardware outputs (rolling tip, speech). The backend runs a profile whose sensor is
``{plugin: remote, connect: HOST:PORT}`` and whose outputs include ``{plugin: remote, connect:
HOST:PORT}``: frames travel cane → backend, output state backend → cane (:mod:`.wire`).

Back-pressure is keep-last: a backend slower than the sensor sees the newest frame, older ones are
dropped and counted. When the link drops, the backend tries to reconnect for ``reconnect_s`` and
then ends its run with a clear error; the cane side's outputs get states without guidance (the
rolling tip goes passive) and the relay waits for the backend to reconnect.
"""

from __future__ import annotations

import socket
import threading
import time

from pydantic import Field, field_validator

from navaid import Output, PluginConfig, PluginError, Sensor, SensorError, hookimpl
from navaid.report import state_record
from navaid.scheduler import LatestSlot
from navaid.state import FRAME_FIELDS

from .wire import PROTOCOL, Link, LinkClosed, decode_frame, parse_address

__all__ = ["RemoteSensor", "RemoteOutput"]


def _check_address(value: str) -> str:
    parse_address(value)
    return value


class BackendLink:
    """The backend's connection to one relay, shared by the remote sensor and output."""

    def __init__(self, address: str, connect_timeout_s: float, reconnect_s: float, log):
        self.address = address
        self.host, self.port = parse_address(address)
        self.connect_timeout_s = connect_timeout_s
        self.reconnect_s = reconnect_s
        self.log = log
        self.frames = LatestSlot()
        self.link: Link | None = None
        self.failure: str | None = None
        self.relay_provides: list[str] = []
        self.sent_times: dict[int, float] = {}
        self.reconnects = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _connect(self, timeout_s: float) -> Link:
        deadline = time.monotonic() + timeout_s
        last = ""
        while not self._stop.is_set():
            try:
                sock = socket.create_connection((self.host, self.port), timeout=2.0)
                sock.settimeout(None)
                link = Link(sock)
                link.send_json(b"H", {"protocol": PROTOCOL, "role": "backend"})
                kind, payload = link.receive()
                if kind != b"H":
                    raise LinkClosed(f"expected a hello, got message type {kind!r}")
                import json

                hello = json.loads(payload)
                if hello.get("protocol") != PROTOCOL:
                    raise LinkClosed(f"relay speaks protocol {hello.get('protocol')}, this backend {PROTOCOL}")
                self.relay_provides = list(hello.get("provides", []))
                return link
            except (OSError, LinkClosed) as exc:
                last = str(exc)
            if time.monotonic() > deadline:
                break
            time.sleep(0.2)
        raise SensorError(f"no relay answers at {self.address} ({last or 'stopped'}); start `navaid relay PROFILE --listen {self.address}` on the cane side")

    def start(self) -> None:
        self.link = self._connect(self.connect_timeout_s)
        self._thread = threading.Thread(target=self._reader, name="navaid-remote-reader", daemon=True)
        self._thread.start()

    def _reader(self) -> None:
        while not self._stop.is_set():
            try:
                kind, payload = self.link.receive()
            except LinkClosed as exc:
                if self._stop.is_set():
                    break
                self.log.error("link to the relay at %s lost (%s); reconnecting for %.0f s", self.address, exc, self.reconnect_s)
                try:
                    self.link = self._connect(self.reconnect_s)
                    self.reconnects += 1
                    self.log.warning("link to the relay at %s restored", self.address)
                    continue
                except SensorError:
                    self.failure = f"link to the relay at {self.address} lost and not restored within {self.reconnect_s:.0f} s: {exc}"
                    break
            if kind == b"F":
                frame, sent = decode_frame(payload)
                self.sent_times[frame.index] = sent
                if len(self.sent_times) > 256:
                    self.sent_times.pop(min(self.sent_times))
                self.frames.put(frame)
            elif kind == b"E":
                break
        self.frames.close()

    def send_state(self, record: dict) -> None:
        if self.link is None:
            raise LinkClosed("not connected")
        self.link.send_json(b"S", record)

    def stop(self) -> None:
        self._stop.set()
        if self.link is not None:
            self.link.close()
        self.frames.close()


#: Open backend links by address, so the remote output finds its sensor's connection.
_LINKS: dict[str, BackendLink] = {}


class RemoteSensorConfig(PluginConfig):
    connect: str = Field(description="HOST:PORT of the cane-side `navaid relay` (e.g. 192.0.2.10:7450); port 1-65535")
    provides: list[str] = Field(["color", "depth"], description="frame fields the relay's sensor delivers (checked on connect): any of color, depth, amplitude, confidence, points, imu, ground_truth_pose, truth")
    connect_timeout_s: float = Field(10.0, gt=0, le=600, description="how long to wait for the relay at start (s, 0-600]")
    reconnect_s: float = Field(5.0, ge=0, le=600, description="how long to try to restore a dropped link before ending the run (s, 0-600)")

    _addr = field_validator("connect")(classmethod(lambda cls, v: _check_address(v)))

    @field_validator("provides")
    @classmethod
    def _known(cls, value: list[str]) -> list[str]:
        unknown = [v for v in value if v not in FRAME_FIELDS]
        if unknown:
            raise ValueError(f"unknown frame fields {unknown}; valid: {', '.join(FRAME_FIELDS)}")
        return value


class RemoteSensor(Sensor):
    """Frames from a cane-side `navaid relay` over TCP (keep-last; reconnects)."""

    name = "remote"
    Config = RemoteSensorConfig
    live = True

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self.provides = tuple(self.config.provides)
        self.link: BackendLink | None = None

    def open(self) -> None:
        self.link = BackendLink(self.config.connect, self.config.connect_timeout_s, self.config.reconnect_s, self.log)
        self.link.start()
        missing = [f for f in self.provides if f not in self.link.relay_provides]
        if missing:
            self.link.stop()
            raise SensorError(f"the relay at {self.config.connect} does not provide {missing} (it provides {self.link.relay_provides})")
        _LINKS[self.config.connect] = self.link

    def read(self):
        while True:
            item = self.link.frames.take(0.2)
            if item is None:
                if self.context.stop_event.is_set():
                    return None
                continue
            if item is LatestSlot.END:
                if self.link.failure:
                    raise SensorError(self.link.failure)
                return None
            return item

    def stats(self) -> dict:
        link = self.link
        return {} if link is None else {"link_dropped_frames": link.frames.dropped, "reconnects": link.reconnects}

    def _close(self) -> None:
        if self.link is not None:
            _LINKS.pop(self.config.connect, None)
            self.link.stop()


class RemoteOutputConfig(PluginConfig):
    connect: str = Field(description="HOST:PORT of the relay; must be the remote sensor's `connect` (port 1-65535)")

    _addr = field_validator("connect")(classmethod(lambda cls, v: _check_address(v)))


class RemoteOutput(Output):
    """Sends each state's non-image fields back to the cane-side relay (its outputs act on them)."""

    name = "remote"
    Config = RemoteOutputConfig

    def open(self) -> None:
        if self.config.connect not in _LINKS:
            raise PluginError(
                f"output `remote` at {self.config.connect} needs the sensor `remote` with the same `connect` in the profile"
            )

    def emit(self, state) -> None:
        link = _LINKS.get(self.config.connect)
        if link is None:
            raise LinkClosed(f"no link to {self.config.connect}")
        record = state_record(state)
        record["sent_time"] = link.sent_times.get(state.frame.index)
        link.send_state(record)


@hookimpl
def navaid_register_plugins(register):
    register(RemoteSensor)
    register(RemoteOutput)


@hookimpl
def navaid_register_commands(cli):
    from .relay import relay_command

    cli.add_command(relay_command)
