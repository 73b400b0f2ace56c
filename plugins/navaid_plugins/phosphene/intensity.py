"""Intensity coding shared by the modes: distances to brightness, and the N intensity levels."""

from __future__ import annotations

import numpy as np

__all__ = ["distance_to_intensity", "quantise"]


def distance_to_intensity(distance_m: np.ndarray, min_range_m: float, max_range_m: float, levels: int) -> np.ndarray:
    """(N,) brightness in [0, 1] of distances (m): 1 at or nearer than ``min_range_m`` falling
    linearly to the lowest lit level at ``max_range_m``; off beyond it and where NaN."""
    d = np.asarray(distance_m, dtype=np.float64)
    lowest = 1.0 / (levels - 1)
    with np.errstate(invalid="ignore"):
        v = 1.0 - (d - min_range_m) / (max_range_m - min_range_m)
        v = np.clip(v, lowest, 1.0)
        lit = np.isfinite(d) & (d > 0) & (d <= max_range_m)
    return np.where(lit, v, 0.0)


def quantise(values: np.ndarray, levels: int) -> np.ndarray:
    """(N,) values in [0, 1] rounded to ``levels`` equally spaced intensities (0 = off, 1 = full)."""
    steps = levels - 1
    return np.round(np.clip(values, 0.0, 1.0) * steps) / steps
