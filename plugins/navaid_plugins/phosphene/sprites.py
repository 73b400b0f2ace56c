"""Sprite renderer: draws a phosphene map's intensities as Gaussian spots on a display image.

Each phosphene's Gaussian stamp (its sub-pixel centre and its own σ) is precomputed once per map
and display (:class:`SpriteRenderer`), so drawing a frame is one scatter-add of N stamps scaled by
the phosphene intensities (numba), the same sum-of-Gaussians percept as pulse2percept's
scoreboard model: I(x, y) = Σ_e a_e exp(−((x − x_e)² + (y − y_e)²) / (2σ_e²)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .phosphene_map import PhospheneMap

__all__ = ["DisplayGeometry", "SpriteRenderer"]


@dataclass(frozen=True)
class DisplayGeometry:
    """A display image sampling the visual field on a regular grid.

    Pixel (row r, column c) has its centre at x = x0 + c·step, y = y0 − r·step degrees (row 0 at
    the top, y up), the sampling convention of pulse2percept's ``xrange/yrange/step`` grids.
    """

    width: int
    height: int
    step_deg: float
    x0_deg: float
    y0_deg: float

    @classmethod
    def fitting(cls, width: int, height: int, field_deg: tuple[float, float]) -> DisplayGeometry:
        """A width × height display centred on the field, scaled so the whole field fits."""
        step = max(field_deg[0] / width, field_deg[1] / height)
        return cls(width, height, step, -(width - 1) / 2.0 * step, (height - 1) / 2.0 * step)

    @classmethod
    def from_ranges(cls, xrange: tuple[float, float], yrange: tuple[float, float], step: float) -> DisplayGeometry:
        """The grid of pulse2percept's ``Grid2D(xrange, yrange, step)``: inclusive ranges (deg)."""
        width = int(round((xrange[1] - xrange[0]) / step)) + 1
        height = int(round((yrange[1] - yrange[0]) / step)) + 1
        return cls(width, height, step, float(xrange[0]), float(yrange[1]))

    def to_pixels(self, positions_deg: np.ndarray) -> np.ndarray:
        """(N, 2) (column, row) pixel coordinates of visual-field positions (degrees)."""
        col = (positions_deg[:, 0] - self.x0_deg) / self.step_deg
        row = (self.y0_deg - positions_deg[:, 1]) / self.step_deg
        return np.column_stack([col, row])


@numba.njit(cache=True, nogil=True, fastmath=True)
def _draw(canvas, gx, gy, rows, cols, values):  # pragma: no cover - compiled
    """Zero ``canvas`` and add every phosphene's separable stamp v · gy ⊗ gx (one thread: on a
    shared 2-core machine numba's parallel loops cost more than they save at this size)."""
    n, k = gx.shape
    canvas[:, :] = 0.0
    for i in range(n):
        v = values[i]
        if v == 0.0:
            continue
        r0 = rows[i]
        c0 = cols[i]
        for a in range(k):
            w = v * gy[i, a]
            if w == 0.0:
                continue
            for b in range(k):
                canvas[r0 + a, c0 + b] += w * gx[i, b]


@numba.njit(cache=True, nogil=True)
def _to_uint8(canvas, pad, out):  # pragma: no cover - compiled
    height, width = out.shape
    for r in range(height):
        for c in range(width):
            v = canvas[r + pad, c + pad] * 255.0
            out[r, c] = 255 if v >= 255.0 else (0 if v <= 0.0 else np.uint8(v + 0.5))


class SpriteRenderer:
    """Renders phosphene intensities of one map on one display.

    ``radius_sigma``: each stamp covers the square ± this many σ around its centre (3 → the tail
    left out is below 1.2 % of the peak). Phosphenes whose stamp misses the display entirely are skipped.
    """

    def __init__(self, phosphenes: PhospheneMap, display: DisplayGeometry, radius_sigma: float = 3.0):
        self.display = display
        centres = display.to_pixels(phosphenes.positions_deg)
        sigma_px = phosphenes.sigmas_deg / display.step_deg
        half = max(1, int(math.ceil(radius_sigma * float(sigma_px.max()))))
        k = 2 * half + 1
        self.pad = k  # any visible stamp fits in the padded canvas
        base = np.rint(centres).astype(np.int64)
        # stamp pixel (a, b) ↔ display pixel (base_row − half + a, base_col − half + b)
        offs = np.arange(k, dtype=np.float64) - half
        dc = base[:, 0:1] + offs[None, :] - centres[:, 0:1]  # (N, k) column offsets (px)
        dr = base[:, 1:2] + offs[None, :] - centres[:, 1:2]
        # the isotropic Gaussian is the product of two 1D Gaussians, cut to ± radius_sigma σ
        s = sigma_px[:, None]
        gx = np.where(np.abs(dc) <= radius_sigma * s, np.exp(-(dc**2) / (2 * s**2)), 0.0)
        gy = np.where(np.abs(dr) <= radius_sigma * s, np.exp(-(dr**2) / (2 * s**2)), 0.0)
        visible = (
            (base[:, 0] + half >= 0)
            & (base[:, 0] - half < display.width)
            & (base[:, 1] + half >= 0)
            & (base[:, 1] - half < display.height)
        )
        self.visible = visible
        self._gx = np.ascontiguousarray(gx[visible], dtype=np.float32)
        self._gy = np.ascontiguousarray(gy[visible], dtype=np.float32)
        # top-left corner of each stamp in the padded canvas
        self._rows = (base[visible, 1] - half + self.pad).astype(np.int64)
        self._cols = (base[visible, 0] - half + self.pad).astype(np.int64)
        self._canvas = np.zeros((display.height + 2 * self.pad, display.width + 2 * self.pad), np.float32)

    def render_float(self, intensities: np.ndarray) -> np.ndarray:
        """(H, W) float32 percept: the sum of the stamps scaled by ``intensities`` (N,)."""
        self._accumulate(intensities)
        p = self.pad
        return self._canvas[p : p + self.display.height, p : p + self.display.width].copy()

    def render(self, intensities: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(H, W) uint8 display image: the percept clipped to [0, 1] and scaled to 0..255."""
        self._accumulate(intensities)
        if out is None:
            out = np.empty((self.display.height, self.display.width), np.uint8)
        _to_uint8(self._canvas, self.pad, out)
        return out

    def _accumulate(self, intensities: np.ndarray) -> None:
        values = np.ascontiguousarray(np.asarray(intensities, dtype=np.float32)[self.visible])
        _draw(self._canvas, self._gx, self._gy, self._rows, self._cols, values)
