"""Floor boxes: rectangles on the floor, (4, 2) corners counter-clockwise, absolute frame (x, y m).

An obstacle's floor box is the axis-aligned bounding box of its floor projection (the paper's
"bounding boxes", in the Manhattan frame), or, for a Euclidean cluster that the axis-aligned box
fits badly (a box or a table turned on the floor), its minimum-area rectangle (OpenCV's
``minAreaRect``, rotating calipers over the convex hull): a box turned 30° has an axis-aligned
box up to 1.8 times its own area, whose corners stick out into free floor in front of it. Our
choice where the paper is silent: the turned rectangle is taken when it covers less than
``ORIENTED_AREA_RATIO`` of the axis-aligned box's area (both grown by the margin: a 0.5 m box
turned more than ~1°; the clusters of axis-aligned boxes in the sim's scenes give 0.99–1.0), so
an axis-aligned cluster keeps the paper's box, not a rectangle tilted by its noise; and only
when at most ``OUTSIDE_FRACTION`` of the rectangle lies outside the axis-aligned box: the
minimum-area rectangle of an L-shaped cluster (a drop's edge joined to the foot of a wall) is a
diagonal one, smaller, but reaching out of the axis-aligned box into free floor (stairs-down
seed 21: 1 × 2 m at 37°, 31–42 % outside; turned boxes in the sim's clutter: ≤ 5 %).
Both contain every point of the cluster.
"""

from __future__ import annotations

import cv2
import numpy as np
from shapely.geometry import Polygon
from shapely.geometry import box as shapely_box

__all__ = ["ORIENTED_AREA_RATIO", "OUTSIDE_FRACTION", "box_corners", "floor_box", "grown", "contains", "distance", "axis_aligned", "bounds"]

ORIENTED_AREA_RATIO = 0.97
OUTSIDE_FRACTION = 0.10


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(4, 2) corners, counter-clockwise, of the axis-aligned box [lo, hi] (x, y)."""
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _axes(box: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rectangle's first corner (2,), unit edge directions (2, 2: rows along its first and
    last edges) and edge lengths (2,)."""
    edges = np.array([box[1] - box[0], box[3] - box[0]])
    lengths = np.linalg.norm(edges, axis=1)
    return box[0], edges / np.maximum(lengths, 1e-12)[:, None], lengths


def _from_axes(origin: np.ndarray, axes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Corners of the rectangle [lo, hi] in the frame (``origin``, ``axes``)."""
    local = box_corners(lo, hi)
    return origin + local @ axes


def floor_box(xy: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: float) -> np.ndarray:
    """The floor box of a cluster's points ``xy`` (n, 2) whose axis-aligned extent grown by
    ``margin`` (m) is [``lo``, ``hi``]: that box, or the minimum-area rectangle grown by
    ``margin`` where it is smaller than ``ORIENTED_AREA_RATIO`` of it and lies within it but for
    ``OUTSIDE_FRACTION`` of its area (module docstring)."""
    aligned = box_corners(lo, hi)
    if len(xy) < 3:
        return aligned
    (cx, cy), (w, h), angle = cv2.minAreaRect(np.ascontiguousarray(xy, np.float32))
    if (w + 2 * margin) * (h + 2 * margin) >= ORIENTED_AREA_RATIO * float(np.prod(hi - lo)):
        return aligned
    # the rectangle from its centre, sides and angle (collinear points give a side of 0: kept
    # as 1 mm, so the box has two edge directions)
    a = np.deg2rad(angle)
    axes = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    half = np.maximum([w, h], 1e-3) / 2.0 + margin
    turned = _from_axes(np.array([cx, cy]) - half @ axes, axes, np.zeros(2), 2.0 * half)
    # a turned box's rectangle lies within its axis-aligned box but for slivers (≤ 5 % of its
    # area in the sim's clutter); an L of two aligned pieces (a drop's edge and a wall's foot)
    # has a smaller diagonal rectangle, 30–40 % of it out in the free floor
    rect = Polygon(turned)
    if rect.difference(shapely_box(*lo, *hi)).area > OUTSIDE_FRACTION * rect.area:
        return aligned
    return turned


def grown(box: np.ndarray, margin: float) -> np.ndarray:
    """The rectangle ``box`` grown by ``margin`` (m) on every side."""
    origin, axes, lengths = _axes(box)
    return _from_axes(origin, axes, np.full(2, -margin), lengths + margin)


def _in_frames(boxes: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point ``p`` (2,) in the frame of each of the rectangles ``boxes`` (..., 4, 2), or the
    points ``p`` (n, 2) in the frame of one rectangle (4, 2): coordinates along the first and
    last edges from the first corner (..., 2), and the edges' lengths (..., 2)."""
    edges = np.stack([boxes[..., 1, :] - boxes[..., 0, :], boxes[..., 3, :] - boxes[..., 0, :]], axis=-2)
    lengths = np.sqrt(np.sum(edges * edges, axis=-1))
    rel = np.asarray(p, np.float64) - boxes[..., 0, :]
    return np.einsum("...ij,...j->...i", edges, rel) / np.maximum(lengths, 1e-12), lengths


def contains(boxes: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Whether the point ``p`` (2,) is strictly inside each of the rectangles ``boxes``
    (..., 4, 2), or each of the points ``p`` (n, 2) inside the rectangle ``boxes`` (4, 2)."""
    s, lengths = _in_frames(boxes, p)
    return np.all((s > 0) & (s < lengths), axis=-1)


def distance(boxes: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Distance (m) from the point ``p`` (2,) to each of the rectangles ``boxes`` (..., 4, 2; 0 inside)."""
    s, lengths = _in_frames(boxes, p)
    return np.linalg.norm(s - np.clip(s, 0.0, lengths), axis=-1)


def axis_aligned(box: np.ndarray) -> bool:
    """Whether the rectangle ``box`` is an axis-aligned box (of :func:`box_corners`)."""
    return bool(box[0, 1] == box[1, 1] and box[1, 0] == box[2, 0])


def bounds(box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The axis-aligned bounds (lo, hi) of ``box``."""
    return box.min(axis=0), box.max(axis=0)
