"""Obstacles remembered while they are in the camera's blind zone (``free-space``'s ``memory_s``).

A head-mounted camera pitched down sees the floor only from some distance on (1.65 m high, 15°
down, 49° vertical field of view: from about 2 m, farther towards the image corners); a low box
or a stair riser the user walks towards leaves the image under its bottom edge while it is still
ahead. With a ``pose`` the absolute frame is fixed to the world (``manhattan-floor`` carries it by
the odometry), so the floor boxes of obstacles seen in earlier frames stay valid.

Each frame (:meth:`BlindZoneMemory.update`) the frame's obstacle boxes are remembered, and a
remembered box is forgotten when

1. it was seen more than ``horizon_s`` ago, or it is farther from the user than the blind zone
   and a margin (``reach_m``: farther boxes are in view, and are seen again before they can
   enter the blind zone; so the memory stays small);
2. it and a box of this frame, each grown by ``tolerance_m`` on every side, cover ≥ 90 % of
   each other: the same obstacle seen again (the new box replaces it; when both are
   axis-aligned, grown to the old one's extent: a box whose end leaves the image a little each
   frame, as the user nears it, would otherwise shrink by a few centimetres a frame and keep
   matching; cluttered seed 9's box stack lost 0.3 m of its near face's width that way. Not a
   turned rectangle: seen partly, it turns by a few degrees from frame to frame, and a cover
   along the new one's edges would grow each frame, without bound: a 0.52 m box on cluttered
   seed 2 grew to 0.77 × 0.79 m that way);
3. this frame has floor points (``free_fraction``, 50 %) in at least half of its ``tolerance_m``
   cells: the view sees floor there (an obstacle that moved, or the edge of floor that was
   only unseen, is forgotten);
4. or it is a guess (a box grown under the image's bottom edge towards the user, since its top
   went on under it) and a box of this frame whose near side the view shows ending meets it
   (the obstacle seen as it is; looking around cluttered seed 2, a box seen at the bottom edge
   for 3 frames and grown 1.1 m was otherwise kept for the whole walk, since the floor there
   stays under the view: median IoU 0.82 against 0.94). A box cut by the image's side that
   meets it leaves it (corridor seed 79: a 0.97 m box in front of the guessed 0.41 m one).

A box that differs from this frame's boxes and where the frame sees no floor is kept: a riser
seen whole from afar and then only in the image's middle (its ends already under the image's
bottom corners) keeps its whole width, and the edge of a drop seen from afar stays where it was
when, nearer, the view finds it farther (the rays then cross the floor plane beyond it). The
remembered boxes that do not contain the user's floor point bound the polygon beside the
frame's own.

This is our addition: the paper's polygon is per frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Polygon

from .boxes import axis_aligned, bounds, box_corners, contains, distance, grown

__all__ = ["BlindZoneMemory"]


@dataclass
class _Remembered:
    time_s: float  # when seen
    box: np.ndarray  # (4, 2) floor rectangle, absolute frame, m (see .boxes)
    guessed: bool = False  # grown under the image's bottom edge towards the user (a guess)
    whole: bool = False  # its near side seen to end where it does

    def __post_init__(self):
        self.lo, self.hi = bounds(self.box)


def _covers(a: _Remembered, b: _Remembered, tol: float) -> bool:
    """Whether ``b`` grown by ``tol`` on every side covers ≥ 90 % of ``a``'s area."""
    if np.any(a.lo > b.hi + tol) or np.any(b.lo - tol > a.hi):
        return False
    poly = Polygon(a.box)
    return shapely.intersection(poly, Polygon(grown(b.box, tol))).area >= 0.9 * poly.area


def _meets(a: _Remembered, b: _Remembered, tol: float) -> bool:
    """Whether ``b`` grown by ``tol`` on every side meets ``a``."""
    if np.any(a.lo > b.hi + tol) or np.any(b.lo - tol > a.hi):
        return False
    return bool(shapely.intersects(Polygon(a.box), Polygon(grown(b.box, tol))))


def _same_box(a: _Remembered, b: _Remembered, tol: float) -> bool:
    """Whether each box, grown by ``tol`` on every side, covers ≥ 90 % of the other."""
    return _covers(a, b, tol) and _covers(b, a, tol)


class _FloorCells:
    """The ``cell_m`` square cells (absolute frame) in which this frame has floor points."""

    def __init__(self, floor_xy: np.ndarray, cell_m: float):
        self.cell_m = cell_m
        if len(floor_xy) == 0:
            self.origin, self.seen = np.zeros(2, np.int64), np.zeros((0, 0), bool)
            return
        ij = np.floor(floor_xy / cell_m).astype(np.int64)
        self.origin = ij.min(axis=0)
        ij -= self.origin
        self.seen = np.zeros(ij.max(axis=0) + 1, bool)
        self.seen[ij[:, 0], ij[:, 1]] = True

    def fraction(self, item: _Remembered) -> float:
        """The share of the cells the rectangle meets (their centres within half a cell of it:
        for an axis-aligned box, every cell that overlaps it) that have floor points."""
        a = np.floor(item.lo / self.cell_m).astype(np.int64)
        b = np.floor(item.hi / self.cell_m).astype(np.int64) + 1
        i, j = np.meshgrid(np.arange(a[0], b[0]), np.arange(a[1], b[1]), indexing="ij")
        centres = (np.stack([i.ravel(), j.ravel()], axis=1) + 0.5) * self.cell_m
        meets = contains(grown(item.box, self.cell_m / 2), centres)
        if not meets.any():
            return 0.0
        ij = np.stack([i.ravel(), j.ravel()], axis=1)[meets] - self.origin
        in_grid = np.all((ij >= 0) & (ij < self.seen.shape), axis=1)
        return float(self.seen[ij[in_grid, 0], ij[in_grid, 1]].sum()) / int(meets.sum())


class BlindZoneMemory:
    """Floor boxes (absolute frame) of the obstacles seen within the last ``horizon_s`` seconds."""

    def __init__(self, horizon_s: float, tolerance_m: float = 0.10, free_fraction: float = 0.5):
        self.horizon_s = horizon_s
        self.tolerance_m = tolerance_m
        self.free_fraction = free_fraction
        self._items: list[_Remembered] = []

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def seen_boxes(self) -> np.ndarray:
        """(K, 4, 2): the remembered boxes that are not guesses (absolute frame, m)."""
        return np.array([item.box for item in self._items if not item.guessed]).reshape(-1, 4, 2)

    def update(self, time_s: float, seen: list[np.ndarray], floor_xy: np.ndarray, origin: np.ndarray,
               reach_m: float, guessed: list[bool] | None = None, whole: list[bool] | None = None) -> list[np.ndarray]:
        """Remember this frame's obstacle boxes ``seen`` ((4, 2) floor rectangles, absolute frame,
        m), forget those the module docstring says, and return the boxes remembered from earlier
        frames, and this frame's boxes grown to a remembered extent, that bound the polygon (not
        containing ``origin``, the user's floor point (x, y)); ``floor_xy`` (n, 2) are this frame's
        floor points (absolute frame, m). Only boxes within ``reach_m`` of ``origin`` are
        remembered (the blind zone and a margin: what is farther is in view, or will be seen
        again before it can enter the blind zone). ``guessed`` and ``whole`` (one per box of
        ``seen``; default all False): the box was grown under the view (a guess), its near side
        is seen ending where it does."""
        near = distance(np.asarray(seen, float).reshape(-1, 4, 2), origin) <= reach_m
        guessed = [False] * len(seen) if guessed is None else guessed
        whole = [False] * len(seen) if whole is None else whole
        fresh = [_Remembered(time_s, np.array(box, float), g, w) for box, ok, g, w in zip(seen, near, guessed, whole) if ok]
        floor = _FloorCells(floor_xy, self.tolerance_m) if self._items else None
        tol = self.tolerance_m
        kept, grown_to = [], set()
        near = distance(np.array([item.box for item in self._items]).reshape(-1, 4, 2), origin) <= reach_m
        for old, ok in zip(self._items, near):
            if time_s - old.time_s > self.horizon_s or not ok:
                continue
            if floor.fraction(old) >= self.free_fraction:
                continue  # seen to be floor now
            if old.guessed and any(new.whole and _meets(old, new, tol) for new in fresh):
                continue  # a guess under the view, replaced by what this frame sees of the obstacle
            same = [k for k, new in enumerate(fresh) if _same_box(old, new, tol)]
            if not same:
                kept.append(old)
            for k in same:  # seen again: the new box, grown to the old one's extent (axis-aligned boxes)
                if axis_aligned(fresh[k].box) and axis_aligned(old.box):
                    lo, hi = np.minimum(fresh[k].lo, old.lo), np.maximum(fresh[k].hi, old.hi)
                    if np.any(lo < fresh[k].lo) or np.any(hi > fresh[k].hi):
                        fresh[k] = replace(fresh[k], box=box_corners(lo, hi))
                        grown_to.add(k)
        self._items = fresh + kept
        bounding = kept + [fresh[k] for k in sorted(grown_to)]
        return [item.box for item in bounding if not contains(item.box, origin)]
