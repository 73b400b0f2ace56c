"""Scene description of the ``sim`` sensor: boxes grouped into labelled items.

Every surface of a sim scene is a face of a :class:`Box` (a cuboid, optionally turned about the
vertical by ``yaw``). Boxes are grouped into :class:`Item`\\ s; one item is one object instance
(one per-pixel label id) with a class name from the recogniser's vocabulary and a ``role`` that
says what the ground truth does with it:

* ``ground``: walkable floor (never blocks the free space);
* ``wall``: walls (their footprint edges are the truth ``walls`` and block the free space);
* ``obstacle``: everything standing on (or sunk into) the floor: furniture, boxes, pillars,
  stair steps, door leaves; listed in the truth ``obstacles`` and blocking the free space;
* ``ceiling``: seen but not labelled (label id 0) and never blocking.

World frame = absolute frame: x, y horizontal (metres), z up, the walker's floor at z = 0.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["Box", "Item", "Path2D", "Scene", "CLASS_NAMES", "ROLES"]

#: Class names a label may carry (the recogniser's and the helmet's vocabulary).
CLASS_NAMES = (
    "ground",
    "wall",
    "doorway",
    "hallway",
    "stairway",
    "table",
    "monitor",
    "parallelepiped",
    "chair",
    "pillar",
    "foot",
)

ROLES = ("ground", "wall", "obstacle", "ceiling")


@dataclass(frozen=True)
class Box:
    """A cuboid: ``center`` (x, y, z) m in the world, ``size`` (sx, sy, sz) m along its own axes,
    ``yaw`` rad about world z (0 = axes aligned with the world), ``material`` a name from
    :data:`navaid_plugins.sim.textures.MATERIALS`."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    material: str = "plaster"

    @staticmethod
    def from_bounds(lo, hi, material: str = "plaster") -> Box:
        """An axis-aligned box spanning ``lo`` to ``hi`` (each (x, y, z), m)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return Box(tuple((lo + hi) / 2), tuple(np.abs(hi - lo)), 0.0, material)

    @property
    def axes(self) -> np.ndarray:
        """3×3 rows: the box's own x, y, z axes in the world."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def z_min(self) -> float:
        return float(self.center[2] - self.size[2] / 2)

    @property
    def z_max(self) -> float:
        return float(self.center[2] + self.size[2] / 2)

    def footprint(self) -> np.ndarray:
        """(4, 2) corners of the floor projection (m, world), counter-clockwise."""
        ax = self.axes[:2, :2]
        hx, hy = self.size[0] / 2, self.size[1] / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return np.asarray(self.center[:2]) + local @ ax

    def faces(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """The six faces as (normal, tangent_u, tangent_v, corners (4, 3)), world frame.

        Texture axes: on vertical faces ``u`` runs horizontally along the face and ``v`` is world
        z; on horizontal faces ``u``/``v`` are the box's own x/y axes.
        """
        ax = self.axes
        half = np.asarray(self.size) / 2
        c = np.asarray(self.center, float)
        out = []
        for k in range(3):
            i, j = [m for m in range(3) if m != k]
            for sign in (-1.0, 1.0):
                n = sign * ax[k]
                fc = c + sign * half[k] * ax[k]
                a, b = half[i] * ax[i], half[j] * ax[j]
                corners = np.array([fc - a - b, fc + a - b, fc + a + b, fc - a + b])
                if k == 2:
                    tu, tv = ax[0], ax[1]
                else:
                    tu, tv = ax[i if i != 2 else j], ax[2]
                out.append((n, tu, tv, corners))
        return out


@dataclass
class Item:
    """One object instance: its ``boxes``, class ``label`` (None = unlabelled, id 0), ``role``
    (see the module docstring), a ``name`` for people, and ``uv_offset`` (m) shifting its
    texture so that identical materials do not repeat across items (pieces of one wall share it).

    ``footprint_each``: the truth lists one obstacle per box (stair steps) instead of one for the
    whole item.
    """

    label: str | None
    role: Literal["ground", "wall", "obstacle", "ceiling"]
    boxes: list[Box]
    name: str = ""
    uv_offset: tuple[float, float] = (0.0, 0.0)
    footprint_each: bool = False

    def __post_init__(self) -> None:
        if self.label is not None and self.label not in CLASS_NAMES:
            raise ValueError(f"unknown class {self.label!r}; valid: {', '.join(CLASS_NAMES)}")
        if self.role not in ROLES:
            raise ValueError(f"unknown role {self.role!r}; valid: {', '.join(ROLES)}")

    @property
    def z_min(self) -> float:
        return min(b.z_min for b in self.boxes)

    @property
    def z_max(self) -> float:
        return max(b.z_max for b in self.boxes)

    def footprint(self) -> np.ndarray:
        """(4, 2) floor-projected bounding rectangle, aligned with the first box's yaw (m)."""
        yaw = self.boxes[0].yaw
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        pts = np.vstack([b.footprint() for b in self.boxes]) @ rot  # into the item frame
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        rect = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        return rect @ rot.T


@dataclass
class Path2D:
    """A walking path: ``points`` (N, 2) waypoints (m, world), ``closed`` for loops."""

    points: np.ndarray
    closed: bool = False

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 2)
        if len(self.points) < 2:
            raise ValueError("a path needs at least two waypoints")


@dataclass
class Scene:
    """A whole sim scene.

    ``start`` (x, y, yaw rad) is where a walker starts (facing +x within ±30° by the absolute
    frame convention); ``paths`` maps trajectory kinds (``straight``, ``turn``, ``loop``) to
    paths; ``destinations`` are named places (x, y) m for the guidance plugin's floorplan.
    ``clearance_height`` (m): boxes starting above it (door lintels) do not block the walker.
    """

    name: str
    items: list[Item]
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    paths: dict[str, Path2D] = field(default_factory=dict)
    destinations: dict[str, tuple[float, float]] = field(default_factory=dict)
    clearance_height: float = 1.9

    def fingerprint(self) -> str:
        """A hash of the geometry, materials and labels (for render caches)."""
        h = hashlib.sha1()
        for item in self.items:
            h.update(json.dumps([item.label, item.role, item.uv_offset]).encode())
            for b in item.boxes:
                h.update(np.asarray([*b.center, *b.size, b.yaw], np.float64).tobytes())
                h.update(b.material.encode())
        return h.hexdigest()

    def label_names(self) -> dict[int, str]:
        """{label id: class name} for every labelled item; ids are 1 + the item's index among
        the labelled items (≤ 255)."""
        return {i: name for i, name in self.item_label_ids().values() if i}

    def item_label_ids(self) -> dict[int, tuple[int, str]]:
        """{item index: (label id, class name)}; unlabelled items get (0, "")."""
        out: dict[int, tuple[int, str]] = {}
        next_id = 1
        for k, item in enumerate(self.items):
            if item.label is None:
                out[k] = (0, "")
            else:
                out[k] = (next_id, item.label)
                next_id += 1
        if next_id > 256:
            raise ValueError(f"scene {self.name!r} has {next_id - 1} labelled items; at most 255")
        return out
