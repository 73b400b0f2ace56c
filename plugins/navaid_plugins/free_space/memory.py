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
   each other: the same obstacle seen again (the new box replaces it, grown to the old one's
   extent: a box whose end leaves the image a little each frame, as the user nears it, would
   otherwise shrink by a few centimetres a frame and keep matching; cluttered seed 9's box
   stack lost 0.3 m of its near face's width that way);
3. or this frame has floor points (``free_fraction``, 50 %) in at least half of its ``tolerance_m``
   cells: the view sees floor there (an obstacle that moved, or the edge of floor that was
   only unseen, is forgotten).

A box that differs from this frame's boxes and where the frame sees no floor is kept: a riser
seen whole from afar and then only in the image's middle (its ends already under the image's
bottom corners) keeps its whole width, and the edge of a drop seen from afar stays where it was
when, nearer, the view finds it farther (the rays then cross the floor plane beyond it). The
remembered boxes that do not contain the user's floor point bound the polygon beside the
frame's own.

This is our addition: the paper's polygon is per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BlindZoneMemory"]


@dataclass
class _Remembered:
    time_s: float  # when seen
    lo: np.ndarray  # (2,) absolute-frame box corner, m
    hi: np.ndarray


def _intersection_area(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray) -> float:
    side = np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b)
    return float(np.prod(side)) if np.all(side > 0) else 0.0


def _same_box(a: _Remembered, b: _Remembered, tol: float) -> bool:
    """Whether each box, grown by ``tol`` on every side, covers ≥ 90 % of the other."""
    return (_intersection_area(a.lo, a.hi, b.lo - tol, b.hi + tol) >= 0.9 * float(np.prod(a.hi - a.lo))
            and _intersection_area(b.lo, b.hi, a.lo - tol, a.hi + tol) >= 0.9 * float(np.prod(b.hi - b.lo)))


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

    def fraction(self, lo: np.ndarray, hi: np.ndarray) -> float:
        """The share of the cells of the box [lo, hi] that have floor points."""
        a = np.floor(lo / self.cell_m).astype(np.int64) - self.origin
        b = np.floor(hi / self.cell_m).astype(np.int64) - self.origin + 1
        total = int(np.prod(b - a))
        a, b = np.clip(a, 0, self.seen.shape), np.clip(b, 0, self.seen.shape)
        if total <= 0 or np.any(b <= a):
            return 0.0
        return float(self.seen[a[0]:b[0], a[1]:b[1]].sum()) / total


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

    def update(self, time_s: float, seen: list[tuple[np.ndarray, np.ndarray]], floor_xy: np.ndarray,
               origin: np.ndarray, reach_m: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Remember this frame's obstacle boxes ``seen`` ((lo, hi) corners, absolute frame, m),
        forget those the module docstring says, and return the (lo, hi) boxes remembered from
        earlier frames, and this frame's boxes grown to a remembered extent, that bound the
        polygon (not containing ``origin``, the user's floor point (x, y)); ``floor_xy`` (n, 2)
        are this frame's floor points (absolute frame, m). Only boxes within ``reach_m`` of
        ``origin`` are remembered (the blind zone and a margin: what is farther is in view, or
        will be seen again before it can enter the blind zone)."""

        def near(lo: np.ndarray, hi: np.ndarray) -> bool:
            return float(np.linalg.norm(np.clip(origin, lo, hi) - origin)) <= reach_m

        fresh = [_Remembered(time_s, np.array(lo, float), np.array(hi, float)) for lo, hi in seen if near(lo, hi)]
        floor = _FloorCells(floor_xy, self.tolerance_m) if self._items else None
        tol = self.tolerance_m
        kept, grown = [], set()
        for old in self._items:
            if time_s - old.time_s > self.horizon_s or not near(old.lo, old.hi):
                continue
            if floor.fraction(old.lo, old.hi) >= self.free_fraction:
                continue  # seen to be floor now
            same = [k for k, new in enumerate(fresh) if _same_box(old, new, tol)]
            if not same:
                kept.append(old)
            for k in same:  # seen again: the new box, grown to the old one's extent
                box = fresh[k]
                lo, hi = np.minimum(box.lo, old.lo), np.maximum(box.hi, old.hi)
                if np.any(lo < box.lo) or np.any(hi > box.hi):
                    box.lo, box.hi = lo, hi
                    grown.add(k)
        self._items = fresh + kept
        bounding = kept + [fresh[k] for k in sorted(grown)]
        return [(item.lo, item.hi) for item in bounding if not (np.all(origin > item.lo) and np.all(origin < item.hi))]
