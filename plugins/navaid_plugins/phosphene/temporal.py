"""Phosphene persistence and fading, for flicker studies.

Each phosphene's displayed brightness b follows its target intensity a through a first-order
response with separate time constants: while a > b it rises with τ_on, while a < b it decays with
τ_off, b ← a + (b − a)·exp(−Δt/τ) with Δt the time between frames (s). τ = 0 follows the target
at once.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Persistence"]


class Persistence:
    """The per-phosphene first-order filter with on/off time constants ``tau_on_s``/``tau_off_s``."""

    def __init__(self, tau_on_s: float = 0.0, tau_off_s: float = 0.0):
        self.tau_on_s = tau_on_s
        self.tau_off_s = tau_off_s
        self._brightness: np.ndarray | None = None
        self._time: float | None = None

    @staticmethod
    def _keep(dt: float, tau: float) -> float:
        """Fraction of the gap to the target that remains after dt seconds."""
        return 0.0 if tau <= 0.0 else math.exp(-max(dt, 0.0) / tau)

    def update(self, target: np.ndarray, timestamp: float) -> np.ndarray:
        """(N,) displayed brightness after the frame at ``timestamp`` (s) asking for ``target``."""
        target = np.asarray(target, dtype=np.float64)
        if self._brightness is None or self._time is None or self._brightness.shape != target.shape:
            self._brightness = target.copy()
        else:
            dt = timestamp - self._time
            keep = np.where(target > self._brightness, self._keep(dt, self.tau_on_s), self._keep(dt, self.tau_off_s))
            self._brightness = target + (self._brightness - target) * keep
        self._time = timestamp
        return self._brightness.copy()
