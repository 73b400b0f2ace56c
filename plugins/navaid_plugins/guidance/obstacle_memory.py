"""Obstacles seen in the last seconds, for steering around them once they have left the view.

A head-mounted camera sees neither the floor just ahead (below the image) nor the sides, so a
table passed at arm's length is out of the current free-space polygon exactly when it matters.
:class:`ObstacleMemory` keeps the floor footprints (absolute frame) of the obstacles of the last
``memory_s`` seconds within ``radius_m`` of the user; what the camera observes now replaces what
was remembered there: a remembered footprint whose centre lies where the current view observes
the floor (:class:`.heading.View`) is dropped, and the current frame's obstacles are added.

Interpretation choice (the papers steer from the current view only): the memory, its span and the
replacement rule. Frames without an ``obstacles`` list (the free-space plugin skipped the frame)
keep the memory as it is.
"""

from __future__ import annotations

import numpy as np

from .heading import View

__all__ = ["ObstacleMemory"]


class ObstacleMemory:
    """Footprints (M, 2) m, absolute frame, with the time (s) they were last seen and their
    centres (the mean of their vertices, m)."""

    def __init__(self, memory_s: float = 10.0, radius_m: float = 6.0):
        self.memory_s = memory_s
        self.radius_m = radius_m
        self.footprints: list[np.ndarray] = []
        self.seen = np.zeros(0)
        self.centres = np.zeros((0, 2))

    def update(self, t: float, footprints: list[np.ndarray] | None, view: View) -> list[np.ndarray]:
        """Forget what is old, far or observed again, add ``footprints`` (None: not measured this
        frame); the footprints to steer around."""
        if footprints is not None:
            keep = (
                (t - self.seen <= self.memory_s)
                & (np.linalg.norm(self.centres - view.origin, axis=1) <= self.radius_m)
                & ~view.contains(self.centres)
            )
            new = [np.asarray(fp, float) for fp in footprints if len(fp) >= 3]
            self.footprints = [fp for fp, k in zip(self.footprints, keep) if k] + new
            self.seen = np.concatenate([self.seen[keep], np.full(len(new), float(t))])
            self.centres = np.concatenate([self.centres[keep], np.array([fp.mean(axis=0) for fp in new]).reshape(-1, 2)])
        return list(self.footprints)
