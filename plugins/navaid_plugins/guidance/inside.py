"""Inside tests of many points against several polygons at once, compiled (numba, ``nogil``).

The corridor search (:func:`.heading.corridor_heading`) tests some ten thousand corridor samples a
frame against the free-space polygon and every remembered obstacle footprint; one compiled pass
with a bounding-box rejection per polygon replaces a NumPy call per polygon and releases the GIL
for the other pipeline stages meanwhile.

The test is the even-odd crossing number (a horizontal ray to +x; an edge counts when it straddles
the point's y, half-open in y so a vertex is counted once), as :func:`navaid.geometry.points_in_polygon`;
points exactly on an edge may fall on either side.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["Polygons", "first_blocked_rows", "load_kernels"]


class Polygons:
    """Several polygons packed for :func:`first_blocked_rows`: vertices (V, 2) m, the start of each
    polygon's vertices in them (P + 1,) and each polygon's bounding box (P, 2) lo / hi."""

    def __init__(self, polygons: list[np.ndarray]):
        polygons = [np.asarray(p, np.float64).reshape(-1, 2) for p in polygons if len(p) >= 3]
        self.vertices = np.concatenate(polygons) if polygons else np.zeros((0, 2))
        self.starts = np.cumsum([0] + [len(p) for p in polygons]).astype(np.int64)
        first = self.starts[:-1]
        self.lo = np.minimum.reduceat(self.vertices, first) if polygons else np.zeros((0, 2))
        self.hi = np.maximum.reduceat(self.vertices, first) if polygons else np.zeros((0, 2))

    def near(self, point: np.ndarray, reach: float) -> "Polygons":
        """The polygons whose bounding box comes within ``reach`` (m) of ``point`` (2,)."""
        gap = np.linalg.norm(np.clip(point, self.lo, self.hi) - point, axis=1)
        keep = np.flatnonzero(gap <= reach)
        return Polygons([self.vertices[self.starts[k] : self.starts[k + 1]] for k in keep])

    def __len__(self) -> int:
        return len(self.starts) - 1


@numba.njit(cache=True, nogil=True, inline="always")
def _crossing_inside(x, y, vertices, first, end):
    """Even-odd test of (x, y) against the polygon ``vertices[first:end]``."""
    inside = False
    j = end - 1
    for k in range(first, end):
        xk, yk, xj, yj = vertices[k, 0], vertices[k, 1], vertices[j, 0], vertices[j, 1]
        if (yk > y) != (yj > y) and x < xk + (xj - xk) * (y - yk) / (yj - yk):
            inside = not inside
        j = k
    return inside


@numba.njit(cache=True, nogil=True, inline="always")
def _inside_one_of(x, y, vertices, starts, lo, hi):
    """Whether (x, y) lies inside one of the packed polygons (bounding boxes first)."""
    for f in range(len(starts) - 1):
        if x < lo[f, 0] or x > hi[f, 0] or y < lo[f, 1] or y > hi[f, 1]:
            continue
        if _crossing_inside(x, y, vertices, starts[f], starts[f + 1]):
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _first_blocked_rows(samples, observed, free_vertices, free_starts, free_lo, free_hi, vertices, starts, lo, hi):
    headings, rows, across = samples.shape[0], samples.shape[1], samples.shape[2]
    first = np.full(headings, rows, np.int64)
    has_free = len(free_starts) > 1
    for h in range(headings):
        for r in range(rows):
            blocked = False
            for a in range(across):
                x, y = samples[h, r, a, 0], samples[h, r, a, 1]
                if has_free and observed[h, r, a] and not _inside_one_of(x, y, free_vertices, free_starts, free_lo, free_hi):
                    blocked = True
                elif _inside_one_of(x, y, vertices, starts, lo, hi):
                    blocked = True
                if blocked:
                    break
            if blocked:
                first[h] = r
                break
    return first


def first_blocked_rows(samples: np.ndarray, observed: np.ndarray, free: Polygons | None, footprints: Polygons) -> np.ndarray:
    """(H,) the first cross-row of each heading's corridor samples (H, R, A, 2) that is blocked (R:
    none): a sample is blocked when it is ``observed`` (H, R, A) and outside the ``free`` polygon
    (the first of it; None: no free-space polygon), or inside any of the ``footprints``. Rows are
    scanned near to far and each heading stops at its first blocked row."""
    free = free if free is not None else Polygons([])
    return _first_blocked_rows(
        np.ascontiguousarray(samples, np.float64), np.ascontiguousarray(observed, np.bool_),
        free.vertices, free.starts, free.lo, free.hi, footprints.vertices, footprints.starts, footprints.lo, footprints.hi,
    )


def load_kernels() -> None:
    """Compile the kernels (or load them from numba's on-disk cache) now, not on the first frame."""
    triangle = Polygons([np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])])
    first_blocked_rows(np.zeros((1, 1, 1, 2)), np.ones((1, 1, 1), np.bool_), triangle, triangle)
    first_blocked_rows(np.zeros((1, 1, 1, 2)), np.ones((1, 1, 1), np.bool_), None, Polygons([]))
