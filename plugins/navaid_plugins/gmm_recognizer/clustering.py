"""Recursive Plane Clustering (RPC, Ye et al. 2016 §V-D) and the recognised objects.

RPC-k (k = 1 … 4: doorway, hallway, stairway, parallelepiped) groups the O_k-planes of G_k into
objects: starting from an unvisited plane it recursively adds every plane of G_k that Q_k links to
a plane already in the group (in either direction). Monitor, table, ground and wall planes are
standalone objects.

An object's geometry is measured in the level frame (:mod:`.up`): ``position`` the centroid of its
points (for a doorway the centre of the opening on the floor), ``extent`` (width, depth, height)
the 2–98 % spread of its patches' boundary samples (where a planar region's extremes lie) along its horizontal principal axes and up; ``distance`` the
horizontal distance from the camera (the user), ``bearing`` atan2(y, x) (rad, positive left of the
camera's facing); ``confidence`` the best confidence of its planes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gmm import CLASSES, PlaneLabel
from .hlf import HlfResult
from .patches import Patch

__all__ = ["RecognisedObject", "cluster_planes", "CLUSTERED"]

CLUSTERED = CLASSES[:4]


@dataclass
class RecognisedObject:
    """One object: class, the indices of its patches, geometry in the level frame (see the
    module docstring) and ``anchor`` the level-frame point used as a waypoint (doorway: the
    opening's centre on the floor; stairway: the first step; others: the position)."""

    cls: str
    patches: list[int]
    confidence: float
    position: np.ndarray
    extent: np.ndarray
    anchor: np.ndarray

    @property
    def distance(self) -> float:
        return float(np.hypot(self.position[0], self.position[1]))

    @property
    def bearing(self) -> float:
        return float(np.arctan2(self.position[1], self.position[0]))


def _groups(members: list[int], Q: np.ndarray) -> list[list[int]]:
    """RPC: connected groups of ``members`` under the links of Q (N×N, either direction)."""
    todo = set(members)
    out = []

    def grow(i: int, group: list[int]) -> None:
        group.append(i)
        for j in list(todo):
            if Q[i, j] or Q[j, i]:
                todo.discard(j)
                grow(j, group)

    while todo:
        i = min(todo)
        todo.discard(i)
        group: list[int] = []
        grow(i, group)
        out.append(sorted(group))
    return out


def _geometry(patches: list[Patch]) -> tuple[np.ndarray, np.ndarray]:
    """(centroid of the patches' points, 2–98 % spreads of their boundary samples along the
    width and depth axes and up)."""
    weights = np.array([len(p.pixels) for p in patches], float)
    centre = np.average([p.centroid for p in patches], axis=0, weights=weights)
    points = np.concatenate([p.sample for p in patches])
    vertical = [p for p in patches if abs(p.normal[2]) < 0.5]
    if vertical:
        n = max(vertical, key=lambda p: p.A).normal
        depth_axis = np.array([n[0], n[1]]) / max(np.hypot(n[0], n[1]), 1e-9)
    else:
        xy = points[:, :2] - centre[:2]
        _, vecs = np.linalg.eigh(xy.T @ xy)
        depth_axis = vecs[:, 0]
    width_axis = np.array([-depth_axis[1], depth_axis[0]])
    values = np.stack([points[:, :2] @ width_axis, points[:, :2] @ depth_axis, points[:, 2]], axis=1)
    lo, hi = np.percentile(values, [2, 98], axis=0)
    return centre, hi - lo


def cluster_planes(patches: list[Patch], labels: list[PlaneLabel], hlf: HlfResult) -> list[RecognisedObject]:
    """The recognised objects (see the module docstring)."""
    objects = []
    for k, cls in enumerate(CLASSES):
        G = [i for i, lab in enumerate(labels) if lab.cls == cls]
        if not G:
            continue
        groups = _groups(G, hlf.Q[k]) if cls in CLUSTERED else [[i] for i in G]
        for group in groups:
            members = [patches[i] for i in group]
            position, extent = _geometry(members)
            anchor = position.copy()
            if cls == "doorway":
                centres = [hlf.door_centres[i] for i in group if i in hlf.door_centres]
                if centres:
                    anchor = np.array([*np.mean(centres, axis=0), 0.0])
                    position = anchor.copy()
            elif cls == "stairway":
                first = min(members, key=lambda p: float(np.hypot(*p.centroid[:2])))
                anchor = first.centroid.copy()
            objects.append(RecognisedObject(cls, group, max(labels[i].confidence for i in group), position, extent, anchor))
    return objects
