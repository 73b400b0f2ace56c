"""Human-intent detection (the CRC paper's HIDI, §II) and keypad overrides.

In active mode the encoder-derived yaw rate ω_c and the gyro-measured yaw rate ω_g agree while
the user complies with the cane's motion; the slip S = ω_c − ω_g grows when the user swings the
cane (or the tip loses traction). |S| above the threshold (paper: 2°/s, the no-slip maximum being
~1°/s) for ``slip_confirm_s`` means "the user wants the white cane" → passive.

Choices where the paper is vague:

* Slip is only judged while the clutch is engaged and has been for ``settle_s`` (the tip is not
  driven otherwise, so ω_c says nothing about compliance).
* In passive mode the clutch is free and the motor encoder no longer sees the tip, so
  "motion-compliance" is judged from the gyro alone: the cane turns no faster than
  ``compliance_rate`` (i.e. the user stopped swinging) continuously for ``debounce_s``.
* A keypad key forces a mode (ACTIVE / PASSIVE) until the AUTO key hands the choice back to the
  detector.
"""

from __future__ import annotations

from dataclasses import dataclass

from .protocol import Key, ModeReason

__all__ = ["IntentDetector", "IntentDecision"]


@dataclass(frozen=True)
class IntentDecision:
    """``active``: the user's intent allows active mode; ``reason`` why; ``forced`` True when
    it comes from the keypad."""

    active: bool
    reason: ModeReason
    forced: bool = False


@dataclass
class IntentDetector:
    """Thresholds in rad/s, durations in s (see the module docstring)."""

    slip_threshold: float
    slip_confirm_s: float
    settle_s: float
    compliance_rate: float
    debounce_s: float

    def __post_init__(self) -> None:
        self.auto_active = True
        self.auto_reason = ModeReason.STARTUP
        self.forced: bool | None = None  # True forced active, False forced passive
        self.slip: float | None = None
        self._engaged_since: float | None = None
        self._slip_since: float | None = None
        self._compliant_since: float | None = None

    def update(self, t: float, omega_c: float, omega_g: float, clutch_engaged: bool) -> None:
        """One telemetry sample at host time ``t`` (s): rates in rad/s, the clutch as reported."""
        if clutch_engaged:
            if self._engaged_since is None:
                self._engaged_since = t
        else:
            self._engaged_since = None
        measurable = self._engaged_since is not None and t - self._engaged_since >= self.settle_s
        self.slip = omega_c - omega_g if measurable else None
        if self.auto_active:
            if self.slip is not None and abs(self.slip) > self.slip_threshold:
                if self._slip_since is None:
                    self._slip_since = t
                if t - self._slip_since >= self.slip_confirm_s:
                    self.auto_active, self.auto_reason = False, ModeReason.SLIP
                    self._slip_since = self._compliant_since = None
            else:
                self._slip_since = None
        else:
            if abs(omega_g) <= self.compliance_rate:
                if self._compliant_since is None:
                    self._compliant_since = t
                if t - self._compliant_since >= self.debounce_s:
                    self.auto_active, self.auto_reason = True, ModeReason.COMPLIANT
                    self._compliant_since = None
            else:
                self._compliant_since = None

    def keypad(self, key: int) -> None:
        """A key press: force active, force passive, or back to automatic selection."""
        if key == Key.ACTIVE:
            self.forced = True
        elif key == Key.PASSIVE:
            self.forced = False
        elif key == Key.AUTO:
            self.forced = None

    def decision(self) -> IntentDecision:
        if self.forced is not None:
            return IntentDecision(self.forced, ModeReason.KEYPAD, forced=True)
        return IntentDecision(self.auto_active, self.auto_reason)
