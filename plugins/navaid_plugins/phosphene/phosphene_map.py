"""Phosphene maps: where each phosphene appears in the visual field and how large it is.

A :class:`PhospheneMap` holds N phosphene centres in degrees of visual angle relative to the
centre of the implant's field (x to the right, y up) and each phosphene's Gaussian diameter in
degrees. Maps come from a regular lattice (rectangular or hexagonal) over a rectangular or
circular field (:func:`lattice_map`), from a preset (:data:`PRESETS`), or from a patient-specific
CSV file (:func:`map_from_csv`); :func:`perturbed` adds the seeded per-phosphene position noise and
electrode dropout of irregular-map studies (helmet paper §1.2).

Diameter convention (our choice; the paper only says "Gaussian"): ``diameter_deg`` is the full
width at half maximum of the Gaussian profile, so σ = diameter / (2 √(2 ln 2)).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "PhospheneMap",
    "FWHM_PER_SIGMA",
    "lattice_map",
    "map_from_csv",
    "perturbed",
    "PRESETS",
    "preset_map",
]

#: full width at half maximum of a Gaussian in units of its σ: 2 √(2 ln 2).
FWHM_PER_SIGMA = 2.0 * math.sqrt(2.0 * math.log(2.0))


@dataclass(frozen=True)
class PhospheneMap:
    """N phosphenes in the visual field.

    Attributes:
        positions_deg: (N, 2) float64 phosphene centres in degrees (x right, y up), relative to
            the centre of the field.
        diameters_deg: (N,) float64 Gaussian FWHM of each phosphene in degrees.
        field_deg: (width, height) of the field the map covers, degrees; the display and the
            virtual phosphene camera span this field.
        spacing_deg: typical centre-to-centre distance between neighbouring phosphenes (degrees),
            the median nearest-neighbour distance.
    """

    positions_deg: np.ndarray
    diameters_deg: np.ndarray
    field_deg: tuple[float, float]

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions_deg, dtype=np.float64).reshape(-1, 2)
        dia = np.broadcast_to(np.asarray(self.diameters_deg, dtype=np.float64), (len(pos),)).copy()
        if np.any(dia <= 0):
            raise ValueError("phosphene diameters must be positive (degrees)")
        object.__setattr__(self, "positions_deg", pos)
        object.__setattr__(self, "diameters_deg", dia)
        object.__setattr__(self, "field_deg", (float(self.field_deg[0]), float(self.field_deg[1])))

    def __len__(self) -> int:
        return len(self.positions_deg)

    @property
    def sigmas_deg(self) -> np.ndarray:
        """(N,) Gaussian σ of each phosphene in degrees."""
        return self.diameters_deg / FWHM_PER_SIGMA

    @property
    def spacing_deg(self) -> float:
        if len(self) < 2:
            return float(max(self.field_deg))
        dist, _ = cKDTree(self.positions_deg).query(self.positions_deg, k=2)
        return float(np.median(dist[:, 1]))

    def neighbours(self, radius_factor: float = 1.6) -> np.ndarray:
        """(N, K) indices of each phosphene's neighbours within ``radius_factor`` × spacing,
        padded with the phosphene's own index (so gathers over it are always valid)."""
        n = len(self)
        tree = cKDTree(self.positions_deg)
        lists = tree.query_ball_point(self.positions_deg, r=radius_factor * self.spacing_deg)
        k = max(1, max((len(x) for x in lists), default=1))
        out = np.repeat(np.arange(n)[:, None], k, axis=1)
        for i, nb in enumerate(lists):
            out[i, : len(nb)] = nb
        return out


def _lattice(
    spacing: float, half_w: float, half_h: float, grid: str
) -> np.ndarray:
    """Lattice points of the given spacing covering at least [-half_w, half_w] × [-half_h, half_h],
    symmetric about the centre (the caller keeps those inside the field)."""
    if grid == "hex":
        dy = spacing * math.sqrt(3.0) / 2.0
        ny = int(math.floor(half_h / dy)) + 1
        rows = []
        for j in range(-ny, ny + 1):
            shift = 0.5 * spacing if j % 2 else 0.0
            nx = int(math.floor((half_w + shift) / spacing)) + 1
            xs = np.arange(-nx, nx + 1) * spacing + shift
            rows.append(np.column_stack([xs, np.full(len(xs), j * dy)]))
        pts = np.concatenate(rows)
    else:
        gx, gy = np.meshgrid(_centred(spacing, half_w), _centred(spacing, half_h))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
    return pts


def _centred(spacing: float, half: float) -> np.ndarray:
    """Equally spaced coordinates centred on 0 whose cells (± spacing/2) lie within ±half."""
    count = max(1, int(math.floor(2.0 * half / spacing + 1e-9)))
    return (np.arange(count) - (count - 1) / 2.0) * spacing


def _inside_field(pts: np.ndarray, half_w: float, half_h: float, field: str) -> np.ndarray:
    if field == "circle":
        return (pts[:, 0] / half_w) ** 2 + (pts[:, 1] / half_h) ** 2 <= 1.0 + 1e-9
    return (np.abs(pts[:, 0]) <= half_w + 1e-9) & (np.abs(pts[:, 1]) <= half_h + 1e-9)


def lattice_map(
    n_phosphenes: int,
    fov_deg: float,
    aspect: float = 1.0,
    grid: Literal["rect", "hex"] = "rect",
    field: Literal["rect", "circle"] = "rect",
    diameter_deg: float | None = None,
) -> PhospheneMap:
    """A regular map of exactly ``n_phosphenes`` phosphenes.

    Args:
        n_phosphenes: target count N_p (paper: 484, 1862), ≥ 1.
        fov_deg: horizontal extent of the field (degrees), > 0.
        aspect: field width / height (> 0); the field is ``fov_deg`` × ``fov_deg / aspect``.
        grid: ``rect`` (square lattice) or ``hex`` (hexagonal lattice, rows offset by half a step).
        field: ``rect`` (rectangular field) or ``circle`` (elliptical field inscribed in it).
        diameter_deg: Gaussian FWHM (degrees); default: the lattice spacing (neighbours touch at
            half maximum).

    The lattice spacing is the largest one whose lattice has at least N_p points inside the
    field (found by bisection); surplus points, the ones farthest from the centre in
    field-normalised distance, are dropped so the count is exactly N_p (our choice: the paper
    gives counts, not layouts).
    """
    if n_phosphenes < 1:
        raise ValueError("n_phosphenes must be ≥ 1")
    half_w, half_h = fov_deg / 2.0, fov_deg / aspect / 2.0

    def points(spacing: float) -> np.ndarray:
        # a phosphene's cell (± spacing / 2) lies inside the field
        pts = _lattice(spacing, half_w, half_h, grid)
        return pts[_inside_field(pts, half_w - spacing / 2.0, half_h - spacing / 2.0, field)]

    lo, hi = 1e-4 * fov_deg, 2.0 * fov_deg  # points(lo) ≥ N, points(hi) small
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if len(points(mid)) >= n_phosphenes:
            lo = mid
        else:
            hi = mid
    pts = points(lo)
    if len(pts) > n_phosphenes:
        norm = np.hypot(pts[:, 0] / half_w, pts[:, 1] / half_h)
        angle = np.arctan2(pts[:, 1], pts[:, 0])
        keep = np.lexsort((angle, norm))[:n_phosphenes]
        pts = pts[np.sort(keep)]
    spacing = lo
    return PhospheneMap(
        positions_deg=pts,
        diameters_deg=np.full(len(pts), diameter_deg if diameter_deg else spacing),
        field_deg=(fov_deg, fov_deg / aspect),
    )


def perturbed(
    phosphenes: PhospheneMap, position_noise_deg: float = 0.0, dropout: float = 0.0, seed: int = 0
) -> PhospheneMap:
    """The map with seeded Gaussian position noise (σ = ``position_noise_deg`` degrees per axis)
    and a fraction ``dropout`` ∈ [0, 1) of phosphenes removed (electrode dropout)."""
    if not 0.0 <= dropout < 1.0:
        raise ValueError("dropout must be in [0, 1)")
    rng = np.random.default_rng(seed)
    pos = phosphenes.positions_deg + rng.normal(0.0, position_noise_deg, phosphenes.positions_deg.shape)
    keep = rng.random(len(pos)) >= dropout
    return replace(phosphenes, positions_deg=pos[keep], diameters_deg=phosphenes.diameters_deg[keep])


def map_from_csv(path: str | Path, field_deg: tuple[float, float] | None = None, diameter_deg: float | None = None) -> PhospheneMap:
    """A patient-specific map from a CSV file with a header row.

    Columns: ``x_deg``, ``y_deg`` (phosphene centre, degrees, x right, y up) and optionally
    ``diameter_deg`` (Gaussian FWHM, degrees). Missing diameters take ``diameter_deg`` or, when
    that is None, the map's median nearest-neighbour spacing. ``field_deg`` defaults to the
    bounding box of the phosphenes grown by one spacing.
    """
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or not {"x_deg", "y_deg"} <= set(rows[0]):
        raise ValueError(f"{path}: a phosphene CSV needs a header with x_deg,y_deg[,diameter_deg]")
    pos = np.array([[float(r["x_deg"]), float(r["y_deg"])] for r in rows])
    provisional = PhospheneMap(pos, np.ones(len(pos)), (1.0, 1.0))
    spacing = provisional.spacing_deg
    default = diameter_deg if diameter_deg else spacing
    dia = np.array([float(r["diameter_deg"]) if r.get("diameter_deg") not in (None, "") else default for r in rows])
    if field_deg is None:
        extent = np.ptp(pos, axis=0) + spacing
        field_deg = (float(extent[0]), float(extent[1]))
    return PhospheneMap(pos, dia, field_deg)


#: name → (N_p, horizontal field of view in degrees, aspect w/h, grid, field, layout note).
#: Argus II: 6 × 10 electrodes over about 11° × 19° (20° diagonal); the 240-electrode array a
#: 12 × 20 rectangular layout; the 1500-electrode subretinal array (Alpha-IMS class) a dense
#: hexagonal array spanning 11°; the paper's maps 484 and 1862 over the Xtion-like 4:3 view.
PRESETS: dict[str, dict] = {
    "argus-ii": {"n_phosphenes": 60, "fov_deg": 19.0, "aspect": 19.0 / 11.0, "grid": "rect", "field": "rect"},
    "array-240": {"n_phosphenes": 240, "fov_deg": 24.0, "aspect": 20.0 / 12.0, "grid": "rect", "field": "rect"},
    "subretinal-1500": {"n_phosphenes": 1500, "fov_deg": 11.0, "aspect": 1.0, "grid": "hex", "field": "rect"},
    "paper-484": {"n_phosphenes": 484, "fov_deg": 40.0, "aspect": 4.0 / 3.0, "grid": "rect", "field": "rect"},
    "paper-1862": {"n_phosphenes": 1862, "fov_deg": 40.0, "aspect": 4.0 / 3.0, "grid": "rect", "field": "rect"},
}


def preset_map(name: str, diameter_deg: float | None = None) -> PhospheneMap:
    """The preset map ``name`` (a key of :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ValueError(f"unknown phosphene preset {name!r}; valid: {', '.join(PRESETS)}")
    return lattice_map(**PRESETS[name], diameter_deg=diameter_deg)
