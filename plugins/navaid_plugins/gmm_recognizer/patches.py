"""Planar patches P_1 … P_N in the level frame and their Basic Features (BF) [O, A, H].

Ye et al. 2016 §V-B: the BFs are the patch's Orientation (angle between its normal and the Z
axis, rad, 0 = horizontal patch, π/2 = vertical), Area (m²) and Height (the maximum Z coordinate
of its points; here above the ground, m). The paper omits the details; here the area is the sum
of the surfaces the patch's grid pixels see on its plane (:meth:`OrganisedCloud.area`), and the
orientation uses |n·z| (a patch has no inside).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .cloud import OrganisedCloud
from .ncc_ransac import PlaneSegment
from .up import LevelFrame


def plane_basis(normal: np.ndarray) -> np.ndarray:
    """2×3 orthonormal in-plane axes of a plane with unit ``normal`` (level frame; the first one
    horizontal unless the plane is horizontal)."""
    nx, ny, nz = normal
    a = np.array([-ny, nx, 0.0])  # z × n
    if a @ a < 1e-6:
        a = np.array([1.0, 0.0, 0.0]) - nx * normal
    a /= np.sqrt(a @ a)
    b = np.array([ny * a[2] - nz * a[1], nz * a[0] - nx * a[2], nx * a[1] - ny * a[0]])  # n × a
    return np.stack([a, b])

__all__ = ["Patch", "make_patches", "plane_basis", "MAX_SAMPLE_POINTS"]

#: points kept per patch for the pairwise distances (a regular subsample of its pixels).
MAX_SAMPLE_POINTS = 160
FREE_TOP_JUMP_M = 0.3
FREE_TOP_SHARE = 0.7
#: a free edge is tested this many grid px beyond it (and the sides up to ``FREE_REACH_PX``).
FREE_GAP_PX = 3
FREE_REACH_PX = 8


@dataclass
class Patch:
    """One planar patch P_i.

    ``normal`` (3,) unit normal in the level frame (towards the camera; up for horizontal
    patches), ``offset`` its plane's d (n·X + d = 0, level frame, m); ``points`` (M, 3) level-frame
    points with z = height above the ground (m); ``sample`` (≤ MAX_SAMPLE_POINTS, 3) of them,
    boundary pixels first; ``centroid`` (3,); ``pixels`` flat grid indices;
    ``O`` orientation (rad), ``A`` area (m²), ``H`` maximum height (m); ``size`` (2,) the 2–98 %
    spread (m) of its boundary samples along its in-plane axes (horizontal first, see :func:`plane_basis`); ``free_top``:
    its upper image edge is a depth edge (above it the range is missing or differs by more than
    ``FREE_TOP_JUMP_M`` — farther, or phase-wrapped — in most of its columns that the image's top
    border does not cut, see :func:`_free_top`), i.e. the surface ends there in space;
    ``free_sides`` (0–2): how many of its left and right image edges are depth edges (see
    :func:`_free_side`); ``bottom_cut``: its lower image edge is the image's bottom border (within
    ``FREE_GAP_PX`` of it in at least half of its columns, see :func:`_bottom_cut`), i.e. the
    surface goes on below the view and where it ends (on the ground or not) is not seen.
    """

    index: int
    normal: np.ndarray
    offset: float
    points: np.ndarray
    sample: np.ndarray
    centroid: np.ndarray
    pixels: np.ndarray
    O: float
    A: float
    H: float
    size: np.ndarray
    free_top: bool
    free_sides: int
    bottom_cut: bool = False

    @property
    def bf(self) -> np.ndarray:
        """The BF vector [O, A, H]."""
        return np.array([self.O, self.A, self.H])

    @property
    def min_height(self) -> float:
        return float(self.points[:, 2].min())

    def distance_to_plane(self, x: np.ndarray) -> np.ndarray:
        """Signed distances (m) of level-frame points (…, 3) to this patch's plane (positive on
        the side its normal points to)."""
        return x @ self.normal + self.offset


@numba.njit(cache=True, nogil=True)
def _edges(label, n, points, valid, jump, share, gap, reach):
    """For a label image (−1 = none, 0…n−1 = patch) and the grid's points (h, w, 3) and
    ``valid`` mask: the boundary mask (4-neighbourhood) and, per patch, whether its top edge and
    its left and right edges are free (see :class:`Patch`: :func:`_free_top` and
    :func:`_free_side` say how) and whether its lower edge is cut by the image's bottom border
    (:func:`_bottom_cut`)."""
    h, w = label.shape
    boundary = np.zeros((h, w), np.bool_)
    top = np.full((n, w), h, np.int64)
    bottom = np.full((n, w), -1, np.int64)
    left = np.full((n, h), w, np.int64)
    right = np.full((n, h), -1, np.int64)
    for v in range(h):
        for u in range(w):
            k = label[v, u]
            if k < 0:
                continue
            if v < top[k, u]:
                top[k, u] = v
            bottom[k, u] = v
            if u < left[k, v]:
                left[k, v] = u
            right[k, v] = u
            if (v == 0 or u == 0 or v == h - 1 or u == w - 1 or label[v - 1, u] != k or label[v + 1, u] != k
                    or label[v, u - 1] != k or label[v, u + 1] != k):
                boundary[v, u] = True
    free_top = np.zeros(n, np.bool_)
    free_side = np.zeros((n, 2), np.bool_)
    bottom_cut = np.zeros(n, np.bool_)
    for k in range(n):
        bottom_cut[k] = _bottom_cut(bottom[k], h, gap)
        free_top[k] = _free_top(points, valid, top[k], h, jump, share, gap)
        free_side[k, 0] = _free_side(points, valid, left[k], -1, w, jump, share, gap, reach)
        free_side[k, 1] = _free_side(points, valid, right[k], 1, w, jump, share, gap, reach)
    return boundary, free_top, free_side, bottom_cut


def _sample(points_grid: np.ndarray, pixels: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    edge = pixels[boundary[pixels]]
    if edge.size > MAX_SAMPLE_POINTS:
        edge = edge[np.linspace(0, edge.size - 1, MAX_SAMPLE_POINTS).astype(int)]
    return points_grid[edge]


@numba.njit(cache=True, nogil=True)
def _range(points, v, u):
    return np.sqrt(points[v, u, 0] ** 2 + points[v, u, 1] ** 2 + points[v, u, 2] ** 2)


@numba.njit(cache=True, nogil=True)
def _free_top(points, valid, top, h, jump, share, gap):
    """Whether a patch's upper edge in the image is a depth edge (see :class:`Patch`); ``top``
    its top row per grid column (h where absent): in at least ``share`` of the columns the
    image's top border does not cut (the top row at least ``gap`` below it; at least 30 % of
    them), the pixel ``gap`` rows above is invalid or its range differs by more than ``jump``."""
    columns = 0
    inside = 0
    free = 0
    for u in range(top.size):
        r = top[u]
        if r >= h:
            continue
        columns += 1
        if r < gap:
            continue
        inside += 1
        if not valid[r - gap, u] or abs(_range(points, r - gap, u) - _range(points, r, u)) > jump:
            free += 1
    if inside == 0 or inside < 0.3 * columns:
        return False
    return free >= share * inside


@numba.njit(cache=True, nogil=True)
def _bottom_cut(bottom, h, gap):
    """Whether a patch's lower edge is the image's bottom border: ``bottom`` its lowest row per
    grid column (−1 where absent) is within ``gap`` rows of the last row in at least half of its
    columns (the grid normals, hence the patches, stop a pixel or two short of the border)."""
    columns = 0
    cut = 0
    for u in range(bottom.size):
        if bottom[u] < 0:
            continue
        columns += 1
        if bottom[u] >= h - 1 - gap:
            cut += 1
    return columns > 0 and 2 * cut >= columns


@numba.njit(cache=True, nogil=True)
def _free_side(points, valid, cols, direction, w, jump, share, gap, reach):
    """Whether a patch's left (``direction`` −1) or right (+1) image edge is a depth edge: in at
    least ``share`` of its rows that the image's border does not cut (``gap`` px beyond the edge
    inside the image; at least 30 % of them), one of the ``reach`` pixels beyond its extreme
    column (``cols``, per grid row; outside 0…w−1 where absent) is invalid or farther by more than
    ``jump`` (a nearer occluder does not end a surface; the ``reach`` spans the ragged
    unassigned margin that a patch's edge leaves)."""
    rows = 0
    inside = 0
    free = 0
    for v in range(cols.size):
        c = cols[v]
        if c < 0 or c >= w:
            continue
        rows += 1
        if c + direction * gap < 0 or c + direction * gap >= w:
            continue
        inside += 1
        here = _range(points, v, c)
        for step in range(1, reach + 1):
            b = min(max(c + direction * step, 0), w - 1)
            if not valid[v, b] or _range(points, v, b) - here > jump:
                free += 1
                break
    if inside == 0 or inside < 0.3 * rows:
        return False
    return free >= share * inside


def make_patches(cloud: OrganisedCloud, segments: list[PlaneSegment], areas: list[float], level: LevelFrame) -> list[Patch]:
    """Level-frame patches with their BFs, in the order of ``segments`` (``areas`` in m²)."""
    R = level.R_level_camera
    grid = cloud.points.reshape(-1, 3).astype(np.float64) @ R.T
    grid[:, 2] += level.camera_height
    label = np.full(cloud.shape, -1, np.int32)
    for i, seg in enumerate(segments):
        label.reshape(-1)[seg.pixels] = i
    boundary, free_top, free_side, bottom_cut = _edges(label, len(segments), cloud.points, cloud.valid, FREE_TOP_JUMP_M, FREE_TOP_SHARE,
                                           FREE_GAP_PX, FREE_REACH_PX)
    boundary = boundary.reshape(-1)
    out = []
    for i, seg in enumerate(segments):
        n = R @ seg.plane[:3]
        pts = grid[seg.pixels]
        if abs(n[2]) > 0.7 and n[2] < 0:  # horizontal: normal up
            n = -n
        c = pts.mean(axis=0)
        offset = float(-n @ c)
        O = float(np.arccos(np.clip(abs(n[2]), 0.0, 1.0)))
        sample = _sample(grid, seg.pixels, boundary)
        lo, hi = np.percentile(sample @ plane_basis(n).T, [2, 98], axis=0)  # the extent is the boundary's
        out.append(Patch(i, n, offset, pts, sample, c, seg.pixels, O, areas[i], float(pts[:, 2].max()), hi - lo,
                         bool(free_top[i]), int(free_side[i].sum()), bool(bottom_cut[i])))
    return out
