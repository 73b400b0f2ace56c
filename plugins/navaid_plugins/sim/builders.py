"""Builders of scene items: floors, ceilings, walls with doorways, tables, monitors, chairs,
boxes, pillars and stairways. The built-in scenes and the YAML loader both use them.

All lengths in metres, angles in radians, positions (x, y) in the world (absolute) frame with
the walker's floor at z = 0. Dimension conventions follow the recogniser's training ranges
(issue 7): stair risers 0.15–0.20 m, treads 0.25–0.35 m; doorways 0.76–1.00 m wide and
2.0–2.1 m high; tables 0.68–0.78 m high; monitors of 19–32 inch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import Box, Item

__all__ = [
    "room_walls",
    "Door",
    "floor",
    "ceiling",
    "wall",
    "window",
    "table",
    "monitor",
    "chair",
    "cuboid",
    "pillar",
    "stairs",
    "SLAB",
]

#: Thickness (m) of floor and ceiling slabs.
SLAB = 0.05
#: Length (m) of wall on each side of a doorway that is labelled ``doorway``, not ``wall``.
JAMB_ZONE = 0.5


@dataclass(frozen=True)
class Door:
    """A doorway in a wall: its centre ``at`` metres from the wall's start, ``width`` and
    ``height`` (m), the ``leaf``: ``none``, ``open`` (swung 90°) or ``ajar`` (``ajar`` radians
    from closed), the ``side`` (+1 left of the wall's direction, −1 right) it swings to, and
    its hinge at the opening's ``start`` or ``end`` (along the wall's direction)."""

    at: float
    width: float = 0.9
    height: float = 2.05
    leaf: str = "open"
    ajar: float = math.radians(60)
    side: int = 1
    hinge: str = "start"


def _offset(rng: np.random.Generator | None) -> tuple[float, float]:
    if rng is None:
        return (0.0, 0.0)
    return (float(rng.uniform(0, 10)), float(rng.uniform(0, 10)))


def floor(rects, material: str = "tiles", z: float = 0.0, rng=None, name: str = "floor") -> Item:
    """A ground item of slabs whose top is at ``z``; ``rects`` = [(x0, y0, x1, y1), ...]."""
    boxes = [Box.from_bounds((x0, y0, z - SLAB), (x1, y1, z), material) for x0, y0, x1, y1 in rects]
    return Item("ground", "ground", boxes, name, _offset(rng))


def ceiling(rects, z: float, material: str = "ceiling", rng=None) -> Item:
    """An unlabelled ceiling item of slabs whose underside is at ``z``."""
    boxes = [Box.from_bounds((x0, y0, z), (x1, y1, z + SLAB), material) for x0, y0, x1, y1 in rects]
    return Item(None, "ceiling", boxes, "ceiling", _offset(rng))


def room_walls(x0, y0, x1, y1, height, thickness, material, doors=None, labels=None, rng=None, name="room") -> list[Item]:
    """Walls whose inner faces bound [x0, x1] × [y0, y1]; sides S (y = y0), E, N, W, each wall
    running in +x or +y. ``material()`` names each side's material (called once per built side,
    in that order); ``doors`` {side: [Door]} with ``at`` measured from x0 or y0; ``labels``
    {side: label, or None to leave the side out}."""
    t = thickness
    doors = doors or {}
    labels = labels or {}
    lines = {
        "S": ((x0, y0 - t / 2), (x1, y0 - t / 2)),
        "E": ((x1 + t / 2, y0), (x1 + t / 2, y1)),
        "N": ((x0, y1 + t / 2), (x1, y1 + t / 2)),
        "W": ((x0 - t / 2, y0), (x0 - t / 2, y1)),
    }
    items: list[Item] = []
    for side, (p0, p1) in lines.items():
        if side in labels and labels[side] is None:
            continue
        items += wall(p0, p1, height, t, material(), doors.get(side, []), labels.get(side, "wall"), rng, name=f"{name}-{side}")
    return items


def wall(
    p0,
    p1,
    height: float = 2.7,
    thickness: float = 0.1,
    material: str = "plaster",
    doors: list[Door] = (),
    label: str = "wall",
    rng=None,
    z0: float = 0.0,
    leaf_material: str = "wood",
    name: str = "wall",
    extend: tuple[bool, bool] = (True, True),
) -> list[Item]:
    """A straight wall from ``p0`` to ``p1`` (x, y), centred on that line, from ``z0`` up to
    ``height``; ``extend`` lengthens it by half its thickness at its start/end so corners close.

    Each doorway cuts an opening; the wall within :data:`JAMB_ZONE` of the opening and the
    lintel above it form a ``doorway`` item; the door leaf (when any) is an obstacle item
    labelled ``doorway``. Returns the items: the ``label`` wall item first (when any of it is
    left), then per door its doorway item and leaf.
    """
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    t = (p1 - p0) / length
    nrm = np.array([-t[1], t[0]])
    yaw = math.atan2(t[1], t[0])
    ext0 = thickness / 2 if extend[0] else 0.0
    ext1 = thickness / 2 if extend[1] else 0.0
    uv = _offset(rng)

    def piece(a: float, b: float, za: float, zb: float) -> Box:
        mid = p0 + t * (a + b) / 2
        return Box((mid[0], mid[1], (za + zb) / 2), (b - a, thickness, zb - za), yaw, material)

    doors = sorted(doors, key=lambda d: d.at)
    cuts = []  # (opening start, opening end, jamb start, jamb end)
    for d in doors:
        a, b = d.at - d.width / 2, d.at + d.width / 2
        if a < -ext0 or b > length + ext1:
            raise ValueError(f"door at {d.at} m (width {d.width}) does not fit in a {length:.2f} m wall")
        cuts.append((a, b, max(-ext0, a - JAMB_ZONE), min(length + ext1, b + JAMB_ZONE)))
    for (_, b0, _, j0), (a1, _, j1, _) in zip(cuts, cuts[1:]):
        if a1 < b0:
            raise ValueError("doorways overlap")
    solid: list[Box] = []
    items: list[Item] = []
    pos = -ext0
    for d, (a, b, ja, jb) in zip(doors, cuts):
        ja = max(ja, pos)
        if ja > pos + 1e-6:
            solid.append(piece(pos, ja, z0, height))
        parts = []
        if a > ja + 1e-6:
            parts.append(piece(ja, a, z0, height))
        if jb > b + 1e-6:
            parts.append(piece(b, jb, z0, height))
        if d.height < height:
            parts.append(piece(a, b, d.height, height))
        pos = jb
        items.append(Item("doorway", "wall", parts, f"{name}-doorway", uv))
        if d.leaf != "none":
            angle = math.pi / 2 if d.leaf == "open" else d.ajar
            along = t if d.hinge == "start" else -t
            hinge = p0 + t * ((a + 0.01) if d.hinge == "start" else (b - 0.01)) + d.side * nrm * thickness / 2
            direction = math.cos(angle) * along + d.side * math.sin(angle) * nrm
            w = d.width - 0.02
            c = hinge + direction * w / 2 + d.side * nrm * 0.02 * math.cos(angle)
            leaf = Box(
                (c[0], c[1], z0 + (d.height - 0.02) / 2),
                (w, 0.04, d.height - 0.02),
                math.atan2(direction[1], direction[0]),
                leaf_material,
            )
            items.append(Item("doorway", "obstacle", [leaf], f"{name}-door-leaf", _offset(rng)))
    if length + ext1 > pos + 1e-6:
        solid.append(piece(pos, length + ext1, z0, height))
    if solid:
        items.insert(0, Item(label, "wall", solid, name, uv))
    return items


def window(p0, p1, z0: float = 0.9, z1: float = 2.1, rng=None) -> Item:
    """A glass pane (IR passes through: no depth) on a wall face, from ``p0`` to ``p1`` (x, y on
    the face, m) and from ``z0`` to ``z1``; it stands 1 cm proud of the face, towards the left
    of p0 → p1."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    t = (p1 - p0) / np.linalg.norm(p1 - p0)
    nrm = np.array([-t[1], t[0]])
    c = (p0 + p1) / 2 + nrm * 0.006
    pane = Box((c[0], c[1], (z0 + z1) / 2), (float(np.linalg.norm(p1 - p0)), 0.012, z1 - z0), math.atan2(t[1], t[0]), "glass")
    return Item("wall", "wall", [pane], "window", _offset(rng))


def table(center, size, height: float = 0.74, yaw: float = 0.0, material: str = "wood", rng=None) -> Item:
    """A table: a 3 cm top of ``size`` (width, depth) m at ``height`` m and four 5 cm legs."""
    cx, cy = center
    w, d = size
    top = 0.03
    c, s = math.cos(yaw), math.sin(yaw)
    boxes = [Box((cx, cy, height - top / 2), (w, d, top), yaw, material)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = sx * (w / 2 - 0.06), sy * (d / 2 - 0.06)
            boxes.append(Box((cx + c * lx - s * ly, cy + s * lx + c * ly, (height - top) / 2), (0.05, 0.05, height - top), yaw, "metal"))
    return Item("table", "obstacle", boxes, "table", _offset(rng))


def monitor(center, inches: float, desk_height: float, yaw: float = 0.0, rng=None) -> Item:
    """A 16:9 monitor of ``inches`` diagonal on a stand on a desk top at ``desk_height``; its
    dark screen faces the box's −y axis, i.e. the direction (sin yaw, −cos yaw)."""
    diag = inches * 0.0254
    w, h = diag * 16 / math.hypot(16, 9), diag * 9 / math.hypot(16, 9)
    cx, cy = center
    c, s = math.cos(yaw), math.sin(yaw)
    lift = 0.12
    front = np.array([s, -c])  # the box's −y axis
    boxes = [
        Box((cx, cy, desk_height + 0.01), (0.22, 0.16, 0.02), yaw, "metal"),
        Box((cx, cy, desk_height + 0.02 + lift / 2), (0.05, 0.03, lift), yaw, "metal"),
        Box((cx, cy, desk_height + lift + h / 2), (w + 0.02, 0.04, h + 0.02), yaw, "metal"),
        Box((cx + front[0] * 0.0225, cy + front[1] * 0.0225, desk_height + lift + h / 2), (w, 0.005, h), yaw, "dark"),
    ]
    return Item("monitor", "obstacle", boxes, f"monitor-{inches:.0f}in", _offset(rng))


def chair(center, yaw: float = 0.0, seat: float = 0.45, material: str = "fabric", rng=None) -> Item:
    """A chair: a seat of ``seat`` × ``seat`` m at 0.46 m, four legs and a backrest on the side
    of the box's −x axis (the chair faces +x turned by ``yaw``)."""
    cx, cy = center
    c, s = math.cos(yaw), math.sin(yaw)

    def at(lx, ly):
        return cx + c * lx - s * ly, cy + s * lx + c * ly

    h = 0.46
    boxes = [Box((*at(0, 0), h - 0.03), (seat, seat, 0.06), yaw, material)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            boxes.append(Box((*at(sx * (seat / 2 - 0.03), sy * (seat / 2 - 0.03)), (h - 0.06) / 2), (0.03, 0.03, h - 0.06), yaw, "metal"))
    boxes.append(Box((*at(-seat / 2 + 0.025, 0), h + 0.22), (0.05, seat, 0.38), yaw, material))
    return Item("chair", "obstacle", boxes, "chair", _offset(rng))


def cuboid(center, size, yaw: float = 0.0, z0: float = 0.0, material: str = "cardboard", rng=None) -> Item:
    """A box (parallelepiped) of ``size`` (sx, sy, sz) m resting on ``z0``."""
    cx, cy = center
    return Item("parallelepiped", "obstacle", [Box((cx, cy, z0 + size[2] / 2), tuple(size), yaw, material)], "box", _offset(rng))


def pillar(center, size=(0.4, 0.4), height: float = 2.7, material: str = "concrete", rng=None) -> Item:
    """A rectangular pillar from the floor to ``height``."""
    cx, cy = center
    return Item("pillar", "obstacle", [Box((cx, cy, height / 2), (size[0], size[1], height), 0.0, material)], "pillar", _offset(rng))


def stairs(
    start,
    direction: str,
    width: float,
    steps: int,
    riser: float,
    tread: float,
    up: bool = True,
    landing: float = 1.0,
    material: str = "concrete",
    rng=None,
) -> list[Item]:
    """A straight flight of ``steps`` steps starting at ``start`` (x, y: the middle of the
    first riser's foot, on the walker's floor) going along ``direction`` (``+x``, ``-x``, ``+y``
    or ``-y``), ``width`` wide.

    ``steps`` counts the risers. Up: solid steps k = 1..N−1 with tops at k·riser, ``tread``
    deep, then the top landing (``landing`` m) at N·riser, all one ``stairway`` item with one
    obstacle per step. Down: the floor ends at ``start``; steps k = 1..N−1 have tops at
    −k·riser and stand on the bottom at −N·riser; the bottom landing (a ``ground`` item,
    ``landing`` m long) follows the last step.
    """
    axis = {"+x": (1, 0), "-x": (-1, 0), "+y": (0, 1), "-y": (0, -1)}[direction]
    f = np.asarray(axis, float)
    side = np.array([-f[1], f[0]])
    p = np.asarray(start, float)
    bottom = -steps * riser

    def block(a: float, b: float, za: float, zb: float) -> Box:
        c0, c1 = p + f * a - side * width / 2, p + f * b + side * width / 2
        lo, hi = np.minimum(c0, c1), np.maximum(c0, c1)
        return Box.from_bounds((lo[0], lo[1], za), (hi[0], hi[1], zb), material)

    uv = _offset(rng)
    boxes = []
    for k in range(1, steps):
        z_top = k * riser if up else -k * riser
        z_low = 0.0 if up else bottom - SLAB
        boxes.append(block((k - 1) * tread, k * tread, z_low, z_top))
    lo = (steps - 1) * tread
    if up:
        boxes.append(block(lo, lo + landing, 0.0, steps * riser))
    items = [Item("stairway", "obstacle", boxes, "stairs-up" if up else "stairs-down", uv, footprint_each=True)]
    if not up:
        items.append(Item("ground", "ground", [block(lo, lo + landing, bottom - SLAB, bottom)], "lower-landing", uv))
    return items
