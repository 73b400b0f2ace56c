"""The organised point cloud the recogniser works on, and its per-pixel normals.

A frame's range data (``points`` of a ToF camera, else ``depth`` back-projected through the
intrinsics) is kept on its pixel grid (an *organised* cloud), subsampled by an integer ``step``
so that the grid is at most ``max_width`` pixels wide: a 176×144 SR4000 frame is used whole, a
640×480 RGB-D frame every 4th pixel (160×120). Neighbours on the grid are neighbours in space
unless the depth jumps, which gives normals without any search:

    n(u, v) ∝ (P(u, v+k) − P(u, v−k)) × (P(u+k, v) − P(u−k, v)),

computed on the points moved along their rays to the 5×5 median depth (edge-preserving denoising of
the ToF range noise; the cloud keeps these denoised points), averaged over a
(2r+1)² window of the grid (the average 3D gradient), oriented towards the camera (n·P < 0) and
normalised. A pixel has no normal when a neighbour is invalid, when the inverse depth (affine in
the pixel coordinates on a plane) is not straight through it (a depth edge), or when the normals
of its window disagree (a crease between two planes). Camera frame OpenCV (x right,
y down, z forward), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from navaid import Frame

__all__ = ["OrganisedCloud", "organised_cloud", "grid_step"]

#: nearest and farthest range used (m): the SR4000 measures 0.1–5 m, a Kinect 0.5–4.5 m.
MIN_Z_M = 0.1
MAX_Z_M = 6.0
#: a ToF pixel whose amplitude × range² is below this fraction of the frame's median sees a dark surface.
DARK_REFLECTIVITY = 0.3
#: fewer noisy pixels without a normal than this are not worth the coarse normals.
MIN_NOISY_PIXELS = 30


@dataclass
class OrganisedCloud:
    """Camera-frame points on a pixel grid.

    ``points`` (h, w, 3) float32 m; ``valid`` (h, w) bool; ``normals`` (h, w, 3) float32 unit
    normals towards the camera, ``has_normal`` (h, w) bool; ``noisy`` (h, w) bool: ToF pixels of
    low confidence (dark surfaces such as a monitor's screen, whose range noise is decimetres); ``step`` the subsampling of the
    frame's pixels (grid pixel (i, j) is frame pixel (i·step, j·step)); ``fx, fy`` the grid's
    focal lengths (px of the grid).
    """

    points: np.ndarray
    valid: np.ndarray
    normals: np.ndarray
    has_normal: np.ndarray
    noisy: np.ndarray
    step: int
    fx: float
    fy: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.points.shape[:2]

    def areas(self, pixels: list[np.ndarray], normals: list[np.ndarray]) -> list[float]:
        """Area (m²) of each surface of unit normal ``normals[k]`` (camera frame) that the grid
        pixels ``pixels[k]`` (flat) see: Σ dA, dA = z³ / (fx·fy·|n·P|), at most 20× the frontal
        area."""
        if not pixels:
            return []
        flat = self.points.reshape(-1, 3)
        starts = np.concatenate([[0], np.cumsum([len(p) for p in pixels])]).astype(np.int64)
        out = _areas(flat, np.concatenate(pixels).astype(np.int64), starts, np.asarray(normals, np.float64), self.fx * self.fy)
        return out.tolist()


@numba.njit(cache=True, nogil=True)
def _areas(points, pixels, starts, normals, fxfy):
    """Σ z³ / (fx·fy·max(|n·P|, 0.05·|P|)) over each run pixels[starts[k]:starts[k+1]]."""
    n = starts.size - 1
    out = np.zeros(n)
    for k in range(n):
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        total = 0.0
        for q in range(starts[k], starts[k + 1]):
            j = pixels[q]
            x, y, z = float(points[j, 0]), float(points[j, 1]), float(points[j, 2])
            cos = max(abs(nx * x + ny * y + nz * z), 0.05 * np.sqrt(x * x + y * y + z * z), 1e-9)
            total += z * z * z / (fxfy * cos)
        out[k] = total
    return out


def grid_step(width: int, max_width: int) -> int:
    """Subsampling step that makes a ``width``-px image at most ``max_width`` grid pixels wide."""
    return max(1, int(np.ceil(width / max_width)))


def _frame_points(frame: Frame) -> np.ndarray:
    if frame.points is not None:
        return np.asarray(frame.points, dtype=np.float32)
    if frame.depth is None:
        raise ValueError("the frame has neither points nor depth")
    k = frame.intrinsics
    z = np.asarray(frame.depth, dtype=np.float32)
    h, w = z.shape
    u = (np.arange(w, dtype=np.float32) - k.cx) / k.fx
    v = (np.arange(h, dtype=np.float32) - k.cy) / k.fy
    return np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1)


@numba.njit(cache=True, nogil=True)
def _gradient_normals(p, valid, k, jump):
    """Unnormalised cross products of the central differences at offset ``k`` (see the module
    docstring) and the mask of pixels that have one."""
    h, w = valid.shape
    out = np.zeros((h, w, 3), np.float32)
    ok = np.zeros((h, w), np.bool_)
    for v in range(k, h - k):
        for u in range(k, w - k):
            if not (valid[v, u] and valid[v, u - k] and valid[v, u + k] and valid[v - k, u] and valid[v + k, u]):
                continue
            # a plane has an affine inverse depth on the grid: a depth edge breaks it
            iz = 1.0 / p[v, u, 2]
            if (abs(1.0 / p[v, u + k, 2] + 1.0 / p[v, u - k, 2] - 2.0 * iz) > jump * iz
                    or abs(1.0 / p[v + k, u, 2] + 1.0 / p[v - k, u, 2] - 2.0 * iz) > jump * iz):
                continue
            ax = p[v, u + k, 0] - p[v, u - k, 0]
            ay = p[v, u + k, 1] - p[v, u - k, 1]
            az = p[v, u + k, 2] - p[v, u - k, 2]
            bx = p[v + k, u, 0] - p[v - k, u, 0]
            by = p[v + k, u, 1] - p[v - k, u, 1]
            bz = p[v + k, u, 2] - p[v - k, u, 2]
            nx = ay * bz - az * by
            ny = az * bx - ax * bz
            nz = ax * by - ay * bx
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            if norm == 0.0:
                continue
            # unit vectors: every pixel weighs the same in the window average
            out[v, u, 0] = nx / norm
            out[v, u, 1] = ny / norm
            out[v, u, 2] = nz / norm
            ok[v, u] = True
    return out, ok


def _median_along_rays(p: np.ndarray, valid: np.ndarray, ksize: int) -> np.ndarray:
    """Points moved along their rays to the ``ksize``² median depth (edge-preserving denoising
    for the normals only; invalid pixels stay 0)."""
    if ksize <= 1:
        return p
    z = p[..., 2]
    zm = cv2.medianBlur(z, ksize)
    scale = np.where(valid & (zm > 0), zm / np.maximum(z, 1e-6), 0.0).astype(np.float32)
    return p * scale[..., None]


@numba.njit(cache=True, nogil=True)
def _window_normals(p, valid, k, radius, jump, agree):
    """(unit normals towards the camera (h, w, 3), mask) at one scale (see the module
    docstring): the (2·radius+1)² window sums of the unit gradient normals and of their count
    (zero outside the image), by running sums along rows then columns."""
    raw, ok = _gradient_normals(p, valid, k, jump)
    h, w = ok.shape
    cnt = ok.astype(np.float64)
    acc = np.zeros((4, h, w))  # Σ n_x, Σ n_y, Σ n_z, count along the rows
    for v in range(h):
        for c in range(4):
            run = 0.0
            for u in range(-radius, w + radius):
                add, sub = u + radius, u - radius - 1
                if add < w:
                    run += cnt[v, add] if c == 3 else raw[v, add, c]
                if sub >= 0 and sub < w:
                    run -= cnt[v, sub] if c == 3 else raw[v, sub, c]
                if u >= 0 and u < w:
                    acc[c, v, u] = run
    total = np.zeros((4, h, w))  # then along the columns
    for c in range(4):
        for u in range(w):
            run = 0.0
            for v in range(-radius, h + radius):
                add, sub = v + radius, v - radius - 1
                if add < h:
                    run += acc[c, add, u]
                if sub >= 0 and sub < h:
                    run -= acc[c, sub, u]
                if v >= 0 and v < h:
                    total[c, v, u] = run
    n = np.zeros((h, w, 3), np.float32)
    has = np.zeros((h, w), np.bool_)
    least = 0.5 * (2 * radius + 1) ** 2
    for v in range(h):
        for u in range(w):
            sx, sy, sz, count = total[0, v, u], total[1, v, u], total[2, v, u], total[3, v, u]
            norm = np.sqrt(sx * sx + sy * sy + sz * sz)
            # a pixel keeps its normal when most of its window has one and the window's normals agree
            if not ok[v, u] or count < least - 1e-9 or norm < agree * max(count, 1.0) or norm < 1e-12:
                continue
            if sx * p[v, u, 0] + sy * p[v, u, 1] + sz * p[v, u, 2] > 0:
                norm = -norm
            n[v, u, 0] = sx / norm
            n[v, u, 1] = sy / norm
            n[v, u, 2] = sz / norm
            has[v, u] = True
    return n, has


def organised_cloud(
    frame: Frame, max_width: int = 176, k: int = 1, smooth_radius: int = 2, jump: float = 0.05, median: int = 5, agree: float = 0.8,
    noisy_confidence: float = 0.35,
) -> OrganisedCloud:
    """The frame's organised cloud with normals (see the module docstring).

    ``max_width`` (px) bounds the grid width; ``k`` (grid px) is the central-difference offset;
    ``smooth_radius`` (grid px) the half-size of the averaging window; ``jump`` (fraction of the
    inverse depth) the largest second difference of the inverse depth that is not a depth edge;
    ``median`` (px, 1, 3 or 5) the window of the median depth the points are moved to;
    ``agree`` the smallest length of the window's mean unit normal (its normals agree). ToF
    pixels with a confidence below ``noisy_confidence`` (0–1) and a reflectivity (amplitude ×
    range²) below ``DARK_REFLECTIVITY`` of the frame's median are marked ``noisy`` (dark surfaces);
    those without a normal at the first scale get one at twice ``k`` and ``smooth_radius`` when it
    exists there (a coarser scale elsewhere would blur the treads of a far stairway into a slope).
    """
    full = _frame_points(frame)
    step = grid_step(full.shape[1], max_width)
    p = np.ascontiguousarray(full[::step, ::step])
    z = p[..., 2]
    valid = np.isfinite(p).all(axis=-1) & (z > MIN_Z_M) & (z < MAX_Z_M)
    p = _median_along_rays(np.where(valid[..., None], p, 0.0).astype(np.float32), valid, median)
    valid &= p[..., 2] > 0
    n, has = _window_normals(p, valid, k, smooth_radius, jump, agree)
    noisy = np.zeros_like(valid)
    if frame.confidence is not None and frame.amplitude is not None and valid.any():
        # a dark surface, not a far one: low confidence and a low reflectivity A·r²
        amp = np.asarray(frame.amplitude, np.float64)[::step, ::step]
        reflectivity = amp * np.einsum("hwc,hwc->hw", p, p)
        dark = reflectivity < DARK_REFLECTIVITY * np.median(reflectivity[valid])
        noisy = valid & dark & (np.asarray(frame.confidence)[::step, ::step] < noisy_confidence)
    todo = noisy & ~has
    if todo.sum() >= MIN_NOISY_PIXELS:
        # the coarse normals, on the bounding box of the pixels that need them (+ the window)
        rows, cols = np.nonzero(todo)
        m = 2 * k + 2 * smooth_radius + 1
        r0, r1 = max(rows.min() - m, 0), min(rows.max() + m + 1, p.shape[0])
        c0, c1 = max(cols.min() - m, 0), min(cols.max() + m + 1, p.shape[1])
        crop = (slice(r0, r1), slice(c0, c1))
        coarse, has_coarse = _window_normals(np.ascontiguousarray(p[crop]), np.ascontiguousarray(valid[crop]), 2 * k, 2 * smooth_radius, jump, agree)
        fill = has_coarse & todo[crop]
        n[crop][fill] = coarse[fill]
        has[crop] |= fill
    n = np.where(has[..., None], n, 0.0).astype(np.float32)
    intr = frame.intrinsics
    return OrganisedCloud(p, valid, n, has, noisy, step, intr.fx / step, intr.fy / step)
