"""Heading sources that need no map.

* :class:`ManhattanHeading`: the helmet paper's moving direction (§4, §5.2: the front vanishing
  point, i.e. the Manhattan axis the user walks along). The walking direction is the user's
  displacement over the last ``window_s`` (the camera's forward axis while standing); the chosen
  axis changes only when the walking direction has stayed within ``45° − hysteresis`` of another
  axis for ``confirm_s``, so it changes once per real turn and never back and forth.
* :func:`corridor_heading`: the direction inside the free-space polygon nearest a preferred
  heading that leaves a clear corridor of the user's width for a look-ahead distance. The polygon
  only knows the camera's field of view (and not the floor just ahead, below the image), so it
  blocks a corridor only where it observes the floor; the obstacles seen in the last seconds
  (:mod:`.obstacle_memory`) block it everywhere.

Angles are headings in the absolute frame: rad, 0 = +x, counter-clockwise (left) positive.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .inside import Polygons, first_blocked_rows

__all__ = ["wrap", "ManhattanHeading", "View", "corridor_heading"]

AXES = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])


def wrap(a: float) -> float:
    """Angle in [-π, π)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class ManhattanHeading:
    """The Manhattan axis the user walks along, with hysteresis."""

    def __init__(self, hysteresis_deg: float = 20.0, confirm_s: float = 0.5, window_s: float = 1.0, min_motion_m: float = 0.15):
        self.accept = math.radians(45.0 - hysteresis_deg)
        self.confirm_s = confirm_s
        self.window_s = window_s
        self.min_motion_m = min_motion_m
        self.track: deque[tuple[float, np.ndarray]] = deque()
        self.axis: float | None = None
        self._candidate: tuple[float, float] | None = None  # (axis, since t)
        self.changes = 0

    def walking_direction(self, t: float, position: np.ndarray, forward: np.ndarray) -> float:
        """Heading of the displacement over the window, or of ``forward`` (2,) while standing."""
        self.track.append((t, np.asarray(position, float)))
        while self.track and self.track[0][0] < t - self.window_s:
            self.track.popleft()
        d = self.track[-1][1] - self.track[0][1]
        if np.linalg.norm(d) >= self.min_motion_m:
            return math.atan2(d[1], d[0])
        return math.atan2(forward[1], forward[0])

    def update(self, t: float, position: np.ndarray, forward: np.ndarray) -> float:
        """The axis heading (rad) after this observation."""
        walk = self.walking_direction(t, position, forward)
        nearest = float(AXES[int(np.argmin([abs(wrap(walk - a)) for a in AXES]))])
        if self.axis is None:
            self.axis = nearest
            return self.axis
        if nearest == self.axis or abs(wrap(walk - nearest)) > self.accept:
            self._candidate = None
            return self.axis
        if self._candidate is None or self._candidate[0] != nearest:
            self._candidate = (nearest, t)
        elif t - self._candidate[1] >= self.confirm_s:
            self.axis = nearest
            self._candidate = None
            self.changes += 1
        return self.axis


@dataclass
class View:
    """The part of the floor the depth camera observes now: a wedge at ``origin`` (2,) m around
    ``facing`` (rad), ``right``/``left`` half-angles (rad), from ``near_m`` (closer floor is below
    the image) to ``range_m`` (the depth range), absolute frame."""

    origin: np.ndarray
    facing: float
    right: float
    left: float
    near_m: float = 1.0
    range_m: float = 4.0

    def contains(self, points: np.ndarray, margin_rad: float = 0.0) -> np.ndarray:
        """(N,) bool: the (N, 2) points inside the wedge shrunk by ``margin_rad`` on each side."""
        d = np.asarray(points, float).reshape(-1, 2) - self.origin
        r = np.hypot(d[:, 0], d[:, 1])
        a = (np.arctan2(d[:, 1], d[:, 0]) - self.facing + math.pi) % (2 * math.pi) - math.pi
        return (r >= self.near_m) & (r <= self.range_m) & (a <= self.left - margin_rad) & (a >= -self.right + margin_rad)


def _corridor_grid(origin: np.ndarray, headings: np.ndarray, width: float, length: float, start: float, step: float) -> np.ndarray:
    """(headings, along, across, 2) points of the corridors ``width`` wide from ``start`` to
    ``length`` m ahead of ``origin`` along each of ``headings`` (rad); across every ≤ 0.1 m."""
    headings = np.asarray(headings, float).reshape(-1)
    u = np.stack([np.cos(headings), np.sin(headings)], axis=1)[:, None, None, :]
    n = np.stack([-np.sin(headings), np.cos(headings)], axis=1)[:, None, None, :]
    along = np.arange(start, length + 1e-9, step)[None, :, None, None]
    across = np.linspace(-width / 2, width / 2, max(3, int(math.ceil(width / 0.1)) + 1))[None, None, :, None]
    return origin + along * u + across * n


def _corridor_samples(origin: np.ndarray, heading: float, width: float, length: float, start: float, step: float) -> np.ndarray:
    """(along, across, 2) points of the corridor of one ``heading`` (see :func:`_corridor_grid`)."""
    return _corridor_grid(origin, np.array([heading]), width, length, start, step)[0]


def corridor_heading(
    polygon: np.ndarray | None,
    origin: np.ndarray,
    preferred: float,
    width_m: float = 0.6,
    look_ahead_m: float = 2.0,
    max_deviation_deg: float = 60.0,
    step_deg: float = 3.0,
    start_m: float = 0.2,
    footprints: list[np.ndarray] | None = None,
    view: View | None = None,
) -> tuple[float, float]:
    """(heading, clear length m): the heading nearest ``preferred`` whose corridor (``width_m``
    wide, from ``start_m`` to ``look_ahead_m`` ahead of ``origin``) is clear, searched within
    ``max_deviation_deg`` first and then round the whole circle (a person can turn on the spot);
    when none is clear for the whole look-ahead, the one clear the farthest.

    A corridor point is blocked when it lies inside an obstacle ``footprints`` polygon (the
    obstacles seen now and remembered), or when it is outside the free-space ``polygon``: only
    where the polygon observes the floor (inside ``view``, 1° in from its edges) when a view is
    given; from 0.5 m ahead otherwise (the polygon's apex, the user's floor point, is narrower
    than the user). Outside the view the free space is unknown and only the footprints count.
    Footprints farther from ``origin`` than the corridor reaches are left out of the test.
    """
    polygon = None if polygon is None or len(polygon) < 3 else np.asarray(polygon, float)
    packed = Polygons(footprints or [])
    if polygon is None and len(packed) == 0:
        return preferred, 0.0
    # only a footprint whose bounding box comes within the corridor's reach can block it
    footprints = packed.near(origin, math.hypot(look_ahead_m, width_m / 2) + 1e-6)
    free = None if polygon is None else Polygons([polygon])
    n = int(max_deviation_deg // step_deg)
    n_all = int(180.0 // step_deg)
    step = 0.1
    # the preferred heading alone first (usually clear), then the rest within ±max_deviation, and
    # only when nothing there is clear, the rest of the circle
    within = [s * i for i in range(1, n + 1) for s in (1, -1)]
    beyond = [s * i for i in range(n + 1, n_all + 1) for s in (1, -1)]
    headings: list[float] = []
    firsts: list[int] = []
    for batch in ([0], within, beyond):
        batch_headings = [wrap(preferred + math.radians(k * step_deg)) for k in batch]
        if not batch_headings:
            continue
        first, rows = _first_blocked(batch_headings, free, footprints, origin, width_m, look_ahead_m, start_m, step, view)
        for heading, f in zip(batch_headings, first):
            if f == rows:
                return heading, look_ahead_m
        headings.extend(batch_headings)
        firsts.extend(int(f) for f in first)
    best, best_len = preferred, -1.0
    for heading, f in zip(headings, firsts):
        clear = start_m + step * f
        if clear > best_len + 1e-9:
            best, best_len = heading, clear
    return best, best_len


def _first_blocked(
    headings: list[float],
    polygon: Polygons | None,
    footprints: Polygons,
    origin: np.ndarray,
    width_m: float,
    look_ahead_m: float,
    start_m: float,
    step: float,
    view: View | None,
) -> tuple[np.ndarray, int]:
    """The first blocked cross-row (H,) of each heading's corridor (see :func:`corridor_heading`)
    and the number of rows (a heading whose first blocked row is that is clear); every heading's
    rows are tested near to far in one compiled pass that stops at the first blocked one."""
    samples = _corridor_grid(origin, np.asarray(headings), width_m, look_ahead_m, start_m, step)
    shape = samples.shape[:3]
    if polygon is None:
        observed = np.zeros(shape, bool)
    elif view is None:  # the polygon's apex is the user's floor point: narrower than the user
        ahead = np.arange(start_m, look_ahead_m + 1e-9, step)[: shape[1]] >= 0.5
        observed = np.broadcast_to(ahead[None, :, None], shape)
    else:
        observed = view.contains(samples.reshape(-1, 2), math.radians(1.0)).reshape(shape)
    return first_blocked_rows(samples, observed, polygon, footprints), shape[1]
