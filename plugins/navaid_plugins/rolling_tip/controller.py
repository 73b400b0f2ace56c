"""The host-side cane controller: heading estimate, mode selection (safety + intent), steering.

Pure logic, no I/O: :class:`CaneController` takes telemetry, keypad events, guidance and faults
with host monotonic timestamps (``time.perf_counter()``, s) and returns the commands to send.
:class:`~navaid_plugins.rolling_tip.output.RollingTipOutput` wires it to the serial link.

Mode rule (safety first): passive whenever there is a fault (link error, telemetry timeout,
exception, firmware fault flag), no guidance, or guidance older than ``guidance_timeout``;
otherwise the intent detector (slip / keypad) decides.

The telemetry timeout counts only time this process was running: when two consecutive
evaluations are more than ``stall_threshold`` apart (the host was frozen, e.g. a C extension
held the interpreter), only ``stall_threshold`` of that gap is held against the link, whose
telemetry is then waiting unread in the port's buffer. A dead link is still noticed when the
host keeps stalling (each gap counts at least ``stall_threshold``). While the host is frozen the
firmware's watchdog is what keeps the cane safe.

Active steering: heading error e = wrap(ψ_desired − ψ_now); commanded yaw rate
ψ̇ = clip(k e, ±ψ̇_max) (paper: ψ̇_max = 30°/s); motor rate α̇ = ψ̇ C L cos θ / r.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

from navaid.state import CaneStatus

from .intent import IntentDetector
from .kinematics import TipGeometry, limit, pitch_from_accel, wrap_angle, yaw_rate_from_gyro
from .protocol import (
    Clutch,
    Fault,
    KeypadEvent,
    Message,
    Mode,
    ModeCode,
    ModeReason,
    MotorKind,
    MotorTarget,
    Telemetry,
)

__all__ = ["ControlSettings", "CaneController", "HeadingEstimator", "reason_text"]

#: firmware fault flags that forbid active mode (WATCHDOG and RX_ERRORS are informational).
BLOCKING_FAULTS = Fault.MOTOR | Fault.ENCODER | Fault.IMU | Fault.POWER


def reason_text(reason: ModeReason) -> str:
    """``ModeReason.NO_GUIDANCE`` → ``"no-guidance"`` (the CaneStatus.reason strings)."""
    return reason.name.lower().replace("_", "-")


@dataclass(frozen=True)
class ControlSettings:
    """Rates in rad/s, durations in s, gain in 1/s."""

    geometry: TipGeometry
    max_yaw_rate: float
    heading_gain: float
    telemetry_timeout: float
    guidance_timeout: float
    pitch_time_constant: float
    resend_interval: float
    stall_threshold: float = 0.1


class HeadingEstimator:
    """The cane's heading ψ in the absolute frame (rad): the last camera heading plus the
    gyro yaw integrated since that camera frame was received.

    The gyro integral Y(t) is kept with host timestamps for a few seconds; a camera reference
    (yaw at host time t_ref) sets offset = yaw − Y(t_ref). Before any reference the heading is
    the integral alone, i.e. the cane starts at heading 0 (+x, the user's initial front).
    """

    def __init__(self, history_s: float = 5.0):
        self.history_s = history_s
        self._t: deque[float] = deque()
        self._y: deque[float] = deque()
        self.integral = 0.0
        self.offset = 0.0

    def add_rate(self, t: float, yaw_rate: float, dt: float) -> None:
        self.integral += yaw_rate * dt
        self._t.append(t)
        self._y.append(self.integral)
        while self._t and self._t[0] < t - self.history_s:
            self._t.popleft()
            self._y.popleft()

    def _integral_at(self, t: float) -> float:
        if not self._t:
            return self.integral
        i = bisect.bisect_right(self._t, t)
        return self._y[max(i - 1, 0)]

    def set_reference(self, yaw: float, t: float) -> None:
        self.offset = yaw - self._integral_at(t)

    @property
    def heading(self) -> float:
        return wrap_angle(self.offset + self.integral)


class CaneController:
    """See the module docstring. ``status`` is the :class:`~navaid.state.CaneStatus` to report."""

    def __init__(self, settings: ControlSettings, intent: IntentDetector):
        self.s = settings
        self.intent = intent
        self.heading = HeadingEstimator()
        self.active = False
        self.reason = ModeReason.STARTUP
        self.mode_switches = 0
        self.passive_reasons: dict[str, int] = {}
        self.guidance: float | None = None
        self.guidance_t: float | None = None
        #: active faults by source ("link", "emit", "control", "shutdown"): (reason, text)
        self.faults: dict[str, tuple[ModeReason, str]] = {}
        self.pitch: float | None = None
        self.omega_c: float | None = None
        self.omega_g: float | None = None
        self.last_telemetry: Telemetry | None = None
        self.last_telemetry_t: float | None = None
        self.keypad_events = 0
        self.firmware_watchdog_trips = 0
        self._accel: tuple[float, float, float] | None = None
        self._last_clutch_send = -math.inf
        self._last_tick: float | None = None
        self.stalls = 0
        self._watchdog_flag = False

    # -- inputs ----------------------------------------------------------------------------
    def set_guidance(self, heading: float | None, t: float) -> None:
        """The desired heading (rad, absolute frame) of a state received at host time ``t``."""
        if heading is None or not math.isfinite(heading):
            self.guidance, self.guidance_t = None, None
        else:
            self.guidance, self.guidance_t = heading, t

    def set_heading_reference(self, yaw: float, t: float) -> None:
        self.heading.set_reference(yaw, t)

    def set_fault(self, source: str, reason: ModeReason, text: str, t: float) -> list[Message]:
        """A fault from ``source`` forces passive until :meth:`clear_fault` of that source."""
        self.faults[source] = (reason, text)
        return self.tick(t)

    def clear_fault(self, source: str) -> None:
        self.faults.pop(source, None)

    def on_keypad(self, event: KeypadEvent, t: float) -> list[Message]:
        if event.pressed:
            self.keypad_events += 1
            self.intent.keypad(event.key)
        return self.tick(t)

    def on_telemetry(self, tel: Telemetry, t: float) -> list[Message]:
        """One telemetry frame received at host time ``t``: update the estimates, the intent, the
        mode, and (in active mode) the motor rate."""
        prev, self.last_telemetry, self.last_telemetry_t = self.last_telemetry, tel, t
        accel = tel.accel_m_s2
        dt = ((tel.time_us - prev.time_us) & 0xFFFFFFFF) * 1e-6 if prev is not None else 0.0
        if self._accel is None or not 0.0 < dt < 0.1:
            self._accel = accel
        else:
            w = min(1.0, dt / self.s.pitch_time_constant)
            self._accel = tuple(a + w * (b - a) for a, b in zip(self._accel, accel))
        self.pitch = pitch_from_accel(self._accel)
        self.omega_g = yaw_rate_from_gyro(tel.gyro_rad_s, self.pitch)
        if prev is not None and 0.0 < dt < 0.1:
            counts = ((tel.encoder - prev.encoder + 2**31) & 0xFFFFFFFF) - 2**31
            alpha_rate = counts * self.s.geometry.rad_per_count / dt
            self.omega_c = self.s.geometry.yaw_from_motor(alpha_rate, self.pitch)
            self.heading.add_rate(t, self.omega_g, dt)
            self.intent.update(t, self.omega_c, self.omega_g, bool(tel.clutch))
        if tel.faults & Fault.WATCHDOG and not self._watchdog_flag:
            self.firmware_watchdog_trips += 1
        self._watchdog_flag = bool(tel.faults & Fault.WATCHDOG)
        commands = self.tick(t)
        if self.active:
            commands.append(self._motor_command())
        return commands

    # -- decisions -------------------------------------------------------------------------
    def _decide(self, t: float) -> tuple[bool, ModeReason]:
        if self.faults:
            return False, next(iter(self.faults.values()))[0]
        if self.last_telemetry_t is None or t - self.last_telemetry_t > self.s.telemetry_timeout:
            return False, ModeReason.LINK_FAULT
        if self.last_telemetry.faults & BLOCKING_FAULTS:
            return False, ModeReason.FIRMWARE_FAULT
        if self.guidance_t is None:
            return False, ModeReason.NO_GUIDANCE
        if t - self.guidance_t > self.s.guidance_timeout:
            return False, ModeReason.STALE_GUIDANCE
        intent = self.intent.decision()
        if intent.active and self.pitch is not None and math.cos(self.pitch) < 0.1:
            return False, ModeReason.STEEP
        if intent.active and intent.reason in (ModeReason.STARTUP, ModeReason.NO_GUIDANCE):
            return True, ModeReason.GUIDANCE
        return intent.active, intent.reason

    def _discount_stall(self, t: float) -> None:
        if self._last_tick is not None:
            gap = t - self._last_tick
            if gap > self.s.stall_threshold:
                self.stalls += 1
                if self.last_telemetry_t is not None:
                    self.last_telemetry_t += gap - self.s.stall_threshold
        if self._last_tick is None or t > self._last_tick:
            self._last_tick = t

    def tick(self, t: float) -> list[Message]:
        """Re-evaluate the mode at host time ``t``; the commands a change (or a firmware state
        that disagrees with the host's) calls for."""
        self._discount_stall(t)
        active, reason = self._decide(t)
        commands: list[Message] = []
        if active != self.active:
            self.active, self.reason = active, reason
            self.mode_switches += 1
            if not active:
                key = reason_text(reason)
                self.passive_reasons[key] = self.passive_reasons.get(key, 0) + 1
            commands += self.mode_commands()
            self._last_clutch_send = t
        else:
            if not active:
                self.reason = reason
            tel = self.last_telemetry
            mismatch = tel is not None and (bool(tel.clutch) != active or tel.mode != int(active))
            if mismatch and t - self._last_clutch_send >= self.s.resend_interval:
                commands += self.mode_commands()
                self._last_clutch_send = t
        return commands

    def mode_commands(self) -> list[Message]:
        """The commands that put the firmware in the host's current mode."""
        mode = Mode(mode=int(ModeCode.ACTIVE if self.active else ModeCode.PASSIVE), reason=int(self.reason))
        stop = MotorTarget(kind=int(MotorKind.RATE), value=0)
        if self.active:
            return [mode, stop, Clutch(engage=1)]
        return [mode, Clutch(engage=0), stop]

    def _motor_command(self) -> MotorTarget:
        error = wrap_angle(self.guidance - self.heading.heading)
        yaw_rate = limit(self.s.heading_gain * error, self.s.max_yaw_rate)
        alpha_rate = self.s.geometry.motor_from_yaw(yaw_rate, self.pitch)
        return MotorTarget(kind=int(MotorKind.RATE), value=int(round(alpha_rate * 1e3)))

    # -- reporting -------------------------------------------------------------------------
    def status(self) -> CaneStatus:
        slip = self.intent.slip
        return CaneStatus(
            mode="active" if self.active else "passive",
            reason=reason_text(self.reason),
            slip_deg_s=None if slip is None else math.degrees(slip),
        )
