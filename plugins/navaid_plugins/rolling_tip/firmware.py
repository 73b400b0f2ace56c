"""The reference firmware: protocol handling, clutch/motor control and the watchdog, over a
:class:`~.cane_model.CaneModel`. Transport-free: :meth:`Firmware.receive` takes bytes from the
host, :meth:`Firmware.step` advances the simulation and returns the bytes to send.

Rules (``docs/cane-protocol.md`` §Firmware behaviour):

* Only frames whose CRC checks and whose type and payload size are valid are acted on; the rest
  are counted (``crc_errors``, ``malformed``) and dropped.
* CLUTCH engage is accepted only in ACTIVE mode with a heartbeat younger than the watchdog
  period; MOTOR_TARGET only drives the motor while the clutch is engaged.
* MODE PASSIVE releases the clutch and stops the motor.
* A hardware fault (MOTOR, ENCODER, IMU, POWER; scripted with :class:`FaultWindow`) releases
  the clutch and refuses to engage it while the fault lasts.
* Watchdog: no HEARTBEAT for ``watchdog_s`` (200 ms) while the clutch is engaged or the mode is
  ACTIVE → clutch released, motor stopped, mode PASSIVE, fault flag WATCHDOG until the host
  engages the clutch again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from .cane_model import CaneModel
from .protocol import (
    Clutch,
    Fault,
    Heartbeat,
    KeypadEvent,
    MalformedMessage,
    Mode,
    ModeCode,
    MotorKind,
    MotorTarget,
    SequenceCounter,
    StreamDecoder,
    Telemetry,
    encode,
    parse_message,
)

__all__ = ["Firmware", "KeyPress", "FaultWindow"]

SLIP_ONSET = math.radians(2.0)  # rad/s: |true slip| above which the user's swing has begun


def _i16(value: float) -> int:
    return max(-32768, min(32767, int(round(value))))


@dataclass(frozen=True)
class FaultWindow:
    """A scripted hardware fault: flag ``fault`` raised from ``t`` for ``duration`` s."""

    t: float
    fault: Fault
    duration: float


@dataclass(frozen=True)
class KeyPress:
    """A scripted keypad press at emulator time ``t`` (s); ``corrupt`` sends it with a bad CRC."""

    t: float
    key: int
    corrupt: bool = False


@dataclass
class Firmware:
    """See the module docstring. Times are emulator seconds (monotonic, from the start)."""

    model: CaneModel
    watchdog_s: float = 0.2
    telemetry_period_s: float = 0.01
    presses: list[KeyPress] = field(default_factory=list)
    fault_windows: list[FaultWindow] = field(default_factory=list)
    angle_max_rate: float = 400.0  # rad/s, motor-shaft slew in ANGLE mode
    angle_gain: float = 50.0  # 1/s, ANGLE mode proportional gain

    def __post_init__(self) -> None:
        self.decoder = StreamDecoder()
        self.rx_seq = SequenceCounter()
        self.tx_seq = SequenceCounter()
        self.clutch = False
        self.mode = ModeCode.PASSIVE
        self.motor_kind = MotorKind.RATE
        self.motor_value = 0
        self.faults = Fault.NONE
        self.last_heartbeat: float | None = None
        self.last_ack = 0
        self.t = 0.0
        self._next_telemetry = 0.0
        self._slip_onset: float | None = None
        self._rx_errors_seen = 0
        self._parse_errors = 0
        self._first_engage: float | None = None
        self.counters: dict[str, Any] = {
            "frames_received": 0,
            "crc_errors": 0,
            "malformed": 0,
            "frames_lost": 0,
            "heartbeats": 0,
            "watchdog_trips": 0,
            "watchdog_latency_ms": None,
            "mode_switches": 0,
            "slip_to_passive_ms": None,
            "slip_to_passive_all_ms": [],
            "rejected_commands": 0,
            "frames_sent": 0,
            "keypad_events_sent": 0,
            "follow_s": 0.0,
            "follow_engaged_s": 0.0,
        }
        self.presses = sorted(self.presses, key=lambda p: p.t)

    # -- host → cane -----------------------------------------------------------------------
    def receive(self, data: bytes, t: float) -> None:
        """Bytes from the host at time ``t``: act on each valid frame at once."""
        for frame in self.decoder.feed(data):
            try:
                message = parse_message(frame)
                if message.TYPE >= 0x80:
                    raise MalformedMessage(f"{message.TYPE.name} is a cane → host message")
            except MalformedMessage:
                self._parse_errors += 1
                continue
            self.counters["frames_received"] += 1
            self.rx_seq.received(frame.seq)
            self.last_ack = frame.seq
            self._handle(message, t)
        self.counters["crc_errors"] = self.decoder.crc_errors
        self.counters["malformed"] = self.decoder.malformed + self._parse_errors
        self.counters["frames_lost"] = self.rx_seq.lost

    def _handle(self, message, t: float) -> None:
        if isinstance(message, Heartbeat):
            self.counters["heartbeats"] += 1
            self.last_heartbeat = t
        elif isinstance(message, Mode):
            new = ModeCode(message.mode) if message.mode in (0, 1) else None
            if new is None:
                self.counters["rejected_commands"] += 1
                return
            if new != self.mode:
                self.counters["mode_switches"] += 1
                self.mode = new
            if new == ModeCode.PASSIVE:
                self._release(t)
        elif isinstance(message, Clutch):
            if message.engage:
                fresh = self.last_heartbeat is not None and t - self.last_heartbeat < self.watchdog_s
                if self.mode != ModeCode.ACTIVE or not fresh or self._hardware_faults():
                    self.counters["rejected_commands"] += 1
                    return
                if not self.clutch:
                    self.clutch = True
                    self.faults &= ~Fault.WATCHDOG
                    if self._first_engage is None:
                        self._first_engage = t
            else:
                self._release(t)
        elif isinstance(message, MotorTarget):
            if message.kind not in (MotorKind.ANGLE, MotorKind.RATE):
                self.counters["rejected_commands"] += 1
                return
            self.motor_kind, self.motor_value = MotorKind(message.kind), message.value

    def _hardware_faults(self) -> Fault:
        present = Fault.NONE
        for window in self.fault_windows:
            if window.t <= self.t < window.t + window.duration:
                present |= window.fault
        return present

    def _release(self, t: float) -> None:
        if self._slip_onset is not None:
            ms = (t - self._slip_onset) * 1e3
            self.counters["slip_to_passive_ms"] = round(ms, 2)
            self.counters["slip_to_passive_all_ms"].append(round(ms, 2))
            self._slip_onset = None
        self.clutch = False
        self.motor_kind, self.motor_value = MotorKind.RATE, 0

    # -- simulation ------------------------------------------------------------------------
    def _motor_rate_target(self) -> float:
        if not self.clutch:
            return 0.0
        if self.motor_kind == MotorKind.RATE:
            return self.motor_value * 1e-3
        error = (self.motor_value - self.model.encoder) * self.model.geometry.rad_per_count
        return max(-self.angle_max_rate, min(self.angle_max_rate, self.angle_gain * error))

    def _watchdog(self, t: float) -> None:
        if not (self.clutch or self.mode == ModeCode.ACTIVE) or self.last_heartbeat is None:
            return
        silent = t - self.last_heartbeat
        if silent >= self.watchdog_s:
            self.counters["watchdog_trips"] += 1
            self.counters["watchdog_latency_ms"] = round(silent * 1e3, 2)
            self.faults |= Fault.WATCHDOG
            self.mode = ModeCode.PASSIVE
            self._release(t)

    def step(self, t: float) -> bytes:
        """Advance the simulation to time ``t`` (s); the telemetry/keypad bytes due by then."""
        dt, self.t = t - self.t, t
        self._watchdog(t)
        if self.clutch and self._hardware_faults():
            self._release(t)
        model = self.model
        model.step(t, dt, self._motor_rate_target(), self.clutch, self._first_engage)
        if self.clutch and abs(model.slip) > SLIP_ONSET and self._slip_onset is None:
            self._slip_onset = t
        if model.phase == "follow" and self._first_engage is not None:
            self.counters["follow_s"] += dt
            if self.clutch:
                self.counters["follow_engaged_s"] += dt
        out = bytearray()
        while self.presses and self.presses[0].t <= t:
            press = self.presses.pop(0)
            frame = bytearray(encode(KeypadEvent(key=press.key, pressed=1), self.tx_seq.take()))
            if press.corrupt:
                frame[-1] ^= 0x5A
            out += frame
            self.counters["keypad_events_sent"] += 1
        if t >= self._next_telemetry:
            self._next_telemetry = max(self._next_telemetry + self.telemetry_period_s, t)
            out += encode(self._telemetry(t), self.tx_seq.take())
            self.counters["frames_sent"] += 1
        return bytes(out)

    def _telemetry(self, t: float) -> Telemetry:
        errors = self.decoder.crc_errors + self.decoder.malformed
        faults = self.faults | self._hardware_faults() | (Fault.RX_ERRORS if errors > self._rx_errors_seen else Fault.NONE)
        self._rx_errors_seen = errors
        g = self.model.gyro()
        a = self.model.accel(t)
        return Telemetry(
            time_us=int(t * 1e6) & 0xFFFFFFFF,
            encoder=max(-(2**31), min(2**31 - 1, self.model.encoder)),
            gyro_x=_i16(g[0] * 1e3),
            gyro_y=_i16(g[1] * 1e3),
            gyro_z=_i16(g[2] * 1e3),
            accel_x=_i16(a[0] * 1e3),
            accel_y=_i16(a[1] * 1e3),
            accel_z=_i16(a[2] * 1e3),
            clutch=int(self.clutch),
            mode=int(self.mode),
            faults=int(faults),
            ack_seq=self.last_ack,
        )

    def status(self) -> dict[str, Any]:
        """The counters and state for the STATUS lines."""
        c = dict(self.counters)
        follow = c.pop("follow_s")
        engaged = c.pop("follow_engaged_s")
        return {
            **c,
            "clutch_engaged": self.clutch,
            "mode": self.mode.name.lower(),
            "faults": int(self.faults),
            "phase": self.model.phase,
            "time_s": round(self.t, 3),
            "yaw_deg": round(math.degrees(self.model.yaw), 3),
            "motor_rate_rad_s": round(self.model.alpha_rate, 3),
            "follow_active_fraction": round(engaged / follow, 4) if follow > 0 else None,
            "follow_time_s": round(follow, 3),
        }
