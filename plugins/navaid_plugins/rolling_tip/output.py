"""Output plugin ``rolling-tip``: the Co-Robotic Cane's Active Rolling Tip over a serial port.

Steers the tip toward ``guidance`` in active mode, frees it (clutch disengaged) in passive mode,
switches by human-intent detection (slip S = ω_c − ω_g) and the keypad, and falls back to passive
on any fault. The control loop runs at the telemetry rate (100 Hz) on the link's reader thread;
:meth:`RollingTipOutput.emit` only hands over the latest guidance and camera heading and reports
the cane's mode as ``cane`` (:class:`~navaid.state.CaneStatus`) into later states.

``uses``:

* ``guidance`` — desired heading (absolute frame, rad). Absent, or older than
  ``guidance_timeout_s`` → passive.
* ``world_from_camera`` — the cane's heading is the camera's forward axis projected on the floor
  (the camera looks along the cane). Absent → ``pose``, taking the odometry frame (first camera
  frame, assumed level) as facing the absolute +x. Neither → the gyro-integrated yaw from the
  start (the user starts facing +x). Between frames the heading is propagated with the gyro.

Faults → passive: serial errors (logged once, with reconnection attempts every
``reconnect_s``), telemetry older than ``telemetry_timeout_s``, an exception while emitting or in
the control loop, firmware fault flags. The firmware releases the clutch by itself when
heartbeats stop (see ``docs/cane-protocol.md``).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any, Mapping

import numpy as np
from pydantic import Field

from navaid import Output, PluginConfig, State

from .controller import CaneController, ControlSettings, reason_text
from .emulator import DEFAULT_GEOMETRY
from .intent import IntentDetector
from .kinematics import TipGeometry
from .link import CaneLink, LinkError
from .protocol import Heartbeat, Key, KeypadEvent, Message, ModeReason, Telemetry

__all__ = ["RollingTipOutput", "RollingTipConfig", "heading_from_state"]


class RollingTipConfig(PluginConfig):
    port: str = Field(description="serial port of the cane's microcontroller, e.g. /dev/ttyACM0 or the emulator's /dev/pts/N")
    baudrate: int = Field(115200, gt=0, description="serial baud rate (bit/s; ignored by ptys)")
    read_timeout_s: float = Field(0.05, gt=0, le=1, description="longest a serial read blocks (s), (0, 1]")
    write_timeout_s: float = Field(0.1, gt=0, le=2, description="a write blocked longer than this is a link fault (s), (0, 2]")
    heartbeat_s: float = Field(0.05, gt=0, le=0.1, description="heartbeat period (s), (0, 0.1]; the firmware's watchdog is 0.2 s")
    telemetry_timeout_s: float = Field(0.2, gt=0, le=1, description="no telemetry for this long → passive (s), (0, 1]; the default matches the firmware's 0.2 s watchdog")
    guidance_timeout_s: float = Field(1.0, gt=0, le=10, description="guidance older than this (since its frame was received) → passive (s), (0, 10]")
    reconnect_s: float = Field(1.0, ge=0, le=60, description="retry opening a lost port every this many seconds (s), 0 = never")
    tip_radius_m: float = Field(DEFAULT_GEOMETRY.tip_radius, gt=0, le=0.2, description="rolling tip radius r (m), (0, 0.2]")
    gear_ratio: float = Field(DEFAULT_GEOMETRY.gear_ratio, gt=0, le=1000, description="gearhead reduction C (motor turns per tip turn), (0, 1000]")
    cane_length_m: float = Field(DEFAULT_GEOMETRY.cane_length, gt=0.3, le=2.0, description="cane length L from the grip pivot to the tip (m), (0.3, 2]")
    counts_per_rev: int = Field(DEFAULT_GEOMETRY.counts_per_rev, gt=0, description="encoder counts per motor-shaft revolution (count), > 0")
    max_yaw_rate_deg_s: float = Field(30.0, gt=0, le=90, description="yaw-rate limit of active steering (deg/s), (0, 90]; the paper's prototype: 30")
    heading_gain: float = Field(2.0, gt=0, le=20, description="commanded yaw rate per heading error (1/s), (0, 20]")
    slip_threshold_deg_s: float = Field(2.0, gt=0, le=30, description="|S| above this means motion-incompliance (deg/s), (0, 30]; paper: 2")
    slip_confirm_s: float = Field(0.02, ge=0, le=0.5, description="|S| must stay above the threshold this long (s), [0, 0.5]")
    engage_settle_s: float = Field(0.03, ge=0, le=1, description="slip is not judged this long after the clutch engages, to let the clutch bite (s), [0, 1]")
    compliance_rate_deg_s: float = Field(10.0, gt=0, le=90, description="in passive, |ω_g| below this counts as compliant motion (deg/s), (0, 90]")
    compliance_debounce_s: float = Field(1.0, ge=0, le=10, description="compliant motion this long → back to active (s), [0, 10]")
    pitch_time_constant_s: float = Field(0.2, gt=0, le=5, description="low-pass time constant of the accelerometer used for the pitch θ (s), (0, 5]")
    resend_s: float = Field(0.1, gt=0, le=1, description="re-send mode/clutch commands when the firmware disagrees, at most this often (s), (0, 1]")


def heading_from_state(state: State) -> float | None:
    """The cane's heading (rad, absolute frame) from the camera pose, or None (see module doc)."""
    if state.world_from_camera is not None:
        forward = np.asarray(state.world_from_camera, dtype=np.float64)[:3, 2]
        if math.hypot(forward[0], forward[1]) > 1e-6:
            return math.atan2(forward[1], forward[0])
    if state.pose is not None:
        forward = np.asarray(state.pose, dtype=np.float64)[:3, 2]
        if math.hypot(forward[0], forward[2]) > 1e-6:
            return math.atan2(-forward[0], forward[2])
    return None


class RollingTipOutput(Output):
    """The CRC's Active Rolling Tip: steering, human-intent detection, passive fallback."""

    name = "rolling-tip"
    Config = RollingTipConfig
    uses = ("guidance", "world_from_camera", "pose")
    provides = ("cane",)

    def open(self) -> None:
        c = self.config
        geometry = TipGeometry(c.tip_radius_m, c.gear_ratio, c.cane_length_m, c.counts_per_rev)
        settings = ControlSettings(
            geometry=geometry,
            max_yaw_rate=math.radians(c.max_yaw_rate_deg_s),
            heading_gain=c.heading_gain,
            telemetry_timeout=c.telemetry_timeout_s,
            guidance_timeout=c.guidance_timeout_s,
            pitch_time_constant=c.pitch_time_constant_s,
            resend_interval=c.resend_s,
            stall_threshold=2 * c.heartbeat_s,
        )
        intent = IntentDetector(
            slip_threshold=math.radians(c.slip_threshold_deg_s),
            slip_confirm_s=c.slip_confirm_s,
            settle_s=c.engage_settle_s,
            compliance_rate=math.radians(c.compliance_rate_deg_s),
            debounce_s=c.compliance_debounce_s,
        )
        self.controller = CaneController(settings, intent)
        self._lock = threading.RLock()
        self._link: CaneLink | None = None
        self._link_lost_at: float | None = None
        self._last_mode: tuple[bool, ModeReason] = (False, ModeReason.STARTUP)
        self._mode_log: list[dict[str, Any]] = []
        self._t0 = time.perf_counter()
        self._active_s = 0.0
        self._last_tick = self._t0
        self.link_losses = 0
        self.exceptions = 0
        self._counters_before: dict[str, int] = {}
        self._stop = threading.Event()
        self._connect(first=True)
        self._heartbeat = threading.Thread(target=self._heartbeat_loop, name="rolling-tip-heartbeat", daemon=True)
        self._heartbeat.start()

    # -- link management -------------------------------------------------------------------
    def _connect(self, first: bool = False) -> bool:
        try:
            link = CaneLink(
                self.config.port,
                self.config.baudrate,
                self.config.read_timeout_s,
                self.config.write_timeout_s,
                on_message=self._on_message,
                on_error=self._on_link_error,
            )
        except LinkError as exc:
            if first:
                self._link_lost_at = time.perf_counter()
                self.link_losses += 1
                self.log.warning("%s: cane in passive (white-cane) mode; retrying every %.1f s", exc, self.config.reconnect_s)
            return False
        with self._lock:
            self._link = link
            self.controller.clear_fault("link")
        if not first:
            self.log.warning("serial link to the cane on %s restored", self.config.port)
        self._link_lost_at = None
        return True

    def _on_link_error(self, link: CaneLink, exc: BaseException) -> None:
        """``link`` failed (reader or writer): passive, one warning, close it."""
        with self._lock:
            if link is not self._link:
                return  # already handled, or an old link
            self._link = None
            self._remember_counters(link)
            self.link_losses += 1
            self._link_lost_at = time.perf_counter()
            self.controller.set_fault("link", ModeReason.LINK_FAULT, f"{type(exc).__name__}: {exc}", time.perf_counter())
            self._note_mode(quiet=True)
        self.log.warning(
            "serial link to the cane on %s lost (%s: %s): cane switched to passive (white-cane) mode; "
            "the run continues without the active tip%s",
            self.config.port,
            type(exc).__name__,
            exc,
            f", reconnecting every {self.config.reconnect_s:g} s" if self.config.reconnect_s else "",
        )
        threading.Thread(target=link.close, daemon=True).start()

    def _remember_counters(self, link: CaneLink) -> None:
        for key, value in link.counters().items():
            self._counters_before[key] = self._counters_before.get(key, 0) + value

    def _send(self, commands: list[Message]) -> None:
        """Send (caller holds the lock); a write failure is a link fault."""
        link = self._link
        if link is None or not commands:
            return
        try:
            link.send(commands)
        except LinkError as exc:
            threading.Thread(target=self._on_link_error, args=(link, exc), daemon=True).start()

    # -- control ---------------------------------------------------------------------------
    def _on_message(self, message: Message, t: float) -> None:
        with self._lock:
            try:
                if isinstance(message, Telemetry):
                    commands = self.controller.on_telemetry(message, t)
                elif isinstance(message, KeypadEvent):
                    commands = self.controller.on_keypad(message, t)
                    known = message.key in Key._value2member_map_
                    self.log.info("keypad: %s pressed", Key(message.key).name.lower() if known else f"key {message.key}")
                else:
                    return
                self.controller.clear_fault("control")
            except Exception as exc:  # noqa: BLE001 - any control fault → passive
                commands = self._exception("control", exc, t)
            self._send(commands)
            self._note_mode()

    def _exception(self, source: str, exc: BaseException, t: float) -> list[Message]:
        self.exceptions += 1
        if self.exceptions <= 3:
            self.log.error("cane %s failed (%s: %s): passive", source, type(exc).__name__, exc)
        return self.controller.set_fault(source, ModeReason.EXCEPTION, f"{type(exc).__name__}: {exc}", t)

    def _note_mode(self, quiet: bool = False) -> None:
        """Log mode changes (unless ``quiet``: the caller logged it) and account active time
        (caller holds the lock)."""
        now = time.perf_counter()
        c = self.controller
        if self._last_mode[0]:
            self._active_s += now - self._last_tick
        self._last_tick = now
        if c.active != self._last_mode[0]:
            if quiet:
                pass
            elif c.reason == ModeReason.LINK_FAULT and not c.active:
                self.log.warning(
                    "no telemetry from the cane on %s for %.2f s: cane switched to passive (white-cane) mode",
                    self.config.port,
                    self.config.telemetry_timeout_s,
                )
            else:
                self.log.info("cane %s (%s)", "active" if c.active else "passive", reason_text(c.reason))
            if len(self._mode_log) < 1000:
                self._mode_log.append(
                    {"t_s": round(now - self._t0, 4), "mode": "active" if c.active else "passive", "reason": reason_text(c.reason)}
                )
        self._last_mode = (c.active, c.reason)

    def _heartbeat_loop(self) -> None:
        period = self.config.heartbeat_s
        next_beat = time.perf_counter()
        while not self._stop.is_set():
            now = time.perf_counter()
            with self._lock:
                try:
                    commands = self.controller.tick(now)
                except Exception as exc:  # noqa: BLE001 - any control fault → passive
                    commands = self._exception("control", exc, now)
                beat = Heartbeat(host_time_ms=int(now * 1e3) & 0xFFFFFFFF)
                self._send([beat, *commands])
                self._note_mode()
            if self._link is None and self.config.reconnect_s and self._link_lost_at is not None:
                if now - self._link_lost_at >= self.config.reconnect_s:
                    self._link_lost_at = now
                    self._connect()
            next_beat += period
            self._stop.wait(max(0.0, next_beat - time.perf_counter()))

    # -- plugin API ------------------------------------------------------------------------
    def emit(self, state: State) -> Mapping[str, Any] | None:
        now = time.perf_counter()
        t_state = state.t_received or now
        with self._lock:
            try:
                guidance = state.guidance
                self.controller.set_guidance(None if guidance is None else float(guidance.heading), t_state)
                yaw = heading_from_state(state)
                if yaw is not None:
                    self.controller.set_heading_reference(yaw, t_state)
                self.controller.clear_fault("emit")
                commands = self.controller.tick(now)
            except Exception as exc:
                self._send(self._exception("emit", exc, now))
                self._note_mode()
                raise
            self._send(commands)
            self._note_mode()
            return {"cane": self.controller.status()}

    def _link_counters(self) -> dict[str, int]:
        counters = dict(self._counters_before)
        if self._link is not None:
            for key, value in self._link.counters().items():
                counters[key] = counters.get(key, 0) + value
        return counters

    def finish(self) -> Mapping[str, Any] | None:
        with self._lock:
            c = self.controller
            self._note_mode()
            return {
                "mode": "active" if c.active else "passive",
                "reason": reason_text(c.reason),
                "mode_switches": c.mode_switches,
                "passive_reasons": dict(c.passive_reasons),
                "active_s": round(self._active_s, 3),
                "keypad_events": c.keypad_events,
                "firmware_watchdog_trips": c.firmware_watchdog_trips,
                "link_losses": self.link_losses,
                "host_stalls": c.stalls,
                "exceptions": self.exceptions,
                "link": self._link_counters(),
                "mode_log": self._mode_log,
            }

    def _close(self) -> None:
        if not hasattr(self, "_stop"):
            return
        self._stop.set()
        self._heartbeat.join(timeout=2.0)
        with self._lock:
            link, self._link = self._link, None
            if link is not None:
                self.controller.set_fault("shutdown", ModeReason.SHUTDOWN, "closing", time.perf_counter())
                try:
                    link.send(self.controller.mode_commands())
                except LinkError:
                    pass
        if link is not None:
            link.close()
