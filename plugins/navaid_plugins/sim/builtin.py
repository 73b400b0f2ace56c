"""The built-in sim scenes. ``build(name, seed)`` makes one; the seed varies its dimensions, its
clutter and its textures, reproducibly.

Every scene is axis-aligned (the Manhattan axes are the world axes), has a floor at z = 0, walls,
a ceiling, a start pose facing +x, the paths ``straight``, ``turn`` (a 90° left or right
turn) and ``loop`` (closed, counter-clockwise, starting mid-edge heading +x), and named destinations for the floorplan. Paths keep at least 0.45 m from walls and obstacles
except through doorways (half the door's width, ≥ 0.35 m).

The start's blind zone is clear: no obstacle stands in the view of the default head camera at
the start (1.65 m up, pitched 15° down, 640×480 at 525 px: the sim sensor's defaults) entirely
below the image's bottom row. The camera first sees the floor ~2.0 m ahead; a box nearer than
that and lower than the bottom row (a 0.4 m box 1.4 m ahead) is in no pixel of the first frame,
and while the walker goes on ahead it only sinks further below the view. No camera-based method
can know it, yet it sits in the free-space polygon's blind zone (from the user's floor point to
the first floor seen, which the polygon takes as free) with its 2D shadow. Such an obstacle,
drawn by a builder, is left out (:func:`clear_start_blind_zone`; the view wedge widened by 4° for
the head's yaw sway); the random draws are the same, so the other items stay as they were.
Seeds 0–199 lose one box in 15 of their 1400 scenes; rendered, none of the 15 is in a pixel of
the first 3 s of its straight or turn walk (one comes into view on a loop, three on a
look-around). Scene files (YAML) are taken as written.

* ``corridor``: a rectangular ring of hallways (1.2–2.5 m wide) around a central block, a side
  room through a doorway; the loop is 20–36 m long.
* ``office``: a room with desks (some with monitors), chairs, cabinets, a window and a doorway
  to a vestibule.
* ``doorway``: two rooms joined by two open doorways, a third ajar one into an alcove.
* ``wall-ahead``: a room walked towards its far wall.
* ``stairs-up`` / ``stairs-down``: a room with a stairwell (3–12 risers of 0.15–0.20 m, treads
  0.25–0.35 m, 0.9–2.0 m wide) in its far wall.
* ``cluttered``: a room with boxes (alone and stacked), pillars, chairs and a table.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
from shapely.geometry import Polygon

from . import builders as b
from .scene import Item, Path2D, Scene

__all__ = ["BUILTIN_SCENES", "build", "clear_start_blind_zone", "hidden_at_start"]

THICKNESS = 0.12
RICH_WALLS = ("poster", "brick", "plaster", "poster-green", "plaster-blue")
SPARSE_WALLS = ("plain", "plain-blue")


class _Style:
    """Random material choices for one scene."""

    def __init__(self, rng: np.random.Generator, feature_sparse: bool):
        self.rng = rng
        self.sparse = feature_sparse

    def wall(self) -> str:
        pool = SPARSE_WALLS if self.sparse else RICH_WALLS
        return str(pool[int(self.rng.integers(len(pool)))])

    def floor(self) -> str:
        return "concrete" if self.sparse else str(self.rng.choice(["tiles", "carpet", "concrete"]))


def _room(x0, y0, x1, y1, height, style: _Style, doors=None, labels=None, rng=None, name="room") -> list[Item]:
    """Walls whose inner faces bound [x0, x1] × [y0, y1]; sides S (y = y0), E, N, W, each wall
    running in +x or +y; ``doors`` {side: [Door]} with ``at`` measured from x0 or y0."""
    return b.room_walls(x0, y0, x1, y1, height, THICKNESS, style.wall, doors, labels, rng, name)


def _loop(x_lo, y_lo, x_hi, y_hi, x_start) -> Path2D:
    """The counter-clockwise rectangle loop starting at (x_start, y_lo) heading +x."""
    return Path2D([(x_start, y_lo), (x_hi, y_lo), (x_hi, y_hi), (x_lo, y_hi), (x_lo, y_lo)], closed=True)


def _ceiling_and_floor(rects, height, style: _Style, rng) -> list[Item]:
    return [b.floor(rects, style.floor(), rng=rng), b.ceiling(rects, height, rng=rng)]


def corridor(rng: np.random.Generator, style: _Style, clutter: float) -> Scene:
    lx, ly = rng.uniform(9.0, 13.0), rng.uniform(6.0, 9.0)
    w = rng.uniform(1.2, 2.5)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    items: list[Item] = []
    # outer walls: hallway along the corridors, plain "wall" where a corridor ends at a corner
    door_x = rng.uniform(3.0, lx - 3.0)
    room_w, room_d = 3.0, rng.uniform(2.4, 3.2)
    outer = {
        "S": ((0.0, -t / 2), (lx, -t / 2), lx),
        "E": ((lx + t / 2, 0.0), (lx + t / 2, ly), ly),
        "N": ((0.0, ly + t / 2), (lx, ly + t / 2), lx),
        "W": ((-t / 2, 0.0), (-t / 2, ly), ly),
    }
    for side, (p0, p1, length) in outer.items():
        p0, p1 = np.asarray(p0), np.asarray(p1)
        u = (p1 - p0) / length
        material = style.wall()
        uv_seed = int(rng.integers(1 << 31))  # one texture offset for all pieces of this wall
        doors = []
        if side == "N":
            leaf = "open" if rng.uniform() < 0.7 else "ajar"
            doors = [b.Door(door_x - w, 0.9, 2.05, leaf, math.radians(rng.uniform(50, 80)), side=1)]
        spans = [(0.0, w, "wall", (True, False)), (w, length - w, "hallway", (False, False)), (length - w, length, "wall", (False, True))]
        for a, c, label, ext in spans:
            door_here = [d for d in doors if label == "hallway"]
            items += b.wall(p0 + u * a, p0 + u * c, h, t, material, door_here, label, np.random.default_rng(uv_seed),
                            name=f"outer-{side}", extend=ext)
    # the central block
    inner = {
        "S": ((w, w + t / 2), (lx - w, w + t / 2)),
        "E": ((lx - w - t / 2, w), (lx - w - t / 2, ly - w)),
        "N": ((w, ly - w - t / 2), (lx - w, ly - w - t / 2)),
        "W": ((w + t / 2, w), (w + t / 2, ly - w)),
    }
    for side, (p0, p1) in inner.items():
        items += b.wall(p0, p1, h, t, style.wall(), [], "hallway", rng, name=f"inner-{side}", extend=(False, False))
    # side room behind the north doorway
    rx0, rx1 = door_x - room_w / 2, door_x + room_w / 2
    items += _room(rx0, ly + t, rx1, ly + t + room_d, h, style, labels={"S": None}, rng=rng, name="side-room")
    # clutter: boxes against the outer walls, clear of corners, the doorway and the centreline
    depth_max = min(0.4, w / 2 - 0.55)
    if depth_max >= 0.2:
        sides = ["S"] + (["E", "W"] if ly - 2 * w - 2.0 > 0.6 else [])
        for _ in range(int(round(rng.integers(1, 4) * clutter))):
            side = str(rng.choice(sides))
            d = rng.uniform(0.2, depth_max)
            s = rng.uniform(0.3, 0.8)
            if side == "S":
                c = (rng.uniform(w + 1.0, lx - w - 1.0), d / 2 + 0.01)
                size = (s, d, rng.uniform(0.3, 1.0))
            else:
                x = lx - d / 2 - 0.01 if side == "E" else d / 2 + 0.01
                c = (x, rng.uniform(w + 1.0, ly - w - 1.0))
                size = (d, s, rng.uniform(0.3, 1.0))
            items.append(b.cuboid(c, size, rng=rng))
    items += _ceiling_and_floor(
        [(-t, -t, lx + t, ly + t), (rx0 - t, ly, rx1 + t, ly + t + room_d + t)], h, style, rng
    )
    y_c = w / 2
    start_x = w + 1.0
    return Scene(
        "corridor",
        items,
        start=(start_x, y_c, 0.0),
        paths={
            "straight": Path2D([(start_x, y_c), (lx - w - 0.5, y_c)]),
            "turn": Path2D([(start_x, y_c), (lx - w / 2, y_c), (lx - w / 2, ly - w - 0.5)]),
            "loop": _loop(w / 2, y_c, lx - w / 2, ly - w / 2, start_x),
        },
        destinations={
            "start": (start_x, y_c),
            "east-end": (lx - w / 2, ly / 2),
            "far-corner": (w / 2, ly - w / 2),
            "side-room": (door_x, ly + t + room_d / 2),
        },
    )


def office(rng: np.random.Generator, style: _Style, clutter: float) -> Scene:
    wx, dy = rng.uniform(8.0, 11.0), rng.uniform(6.5, 8.5)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    door_x = rng.uniform(1.4, 2.2)
    items = _room(0, 0, wx, dy, h, style, doors={"N": [b.Door(door_x, rng.uniform(0.8, 1.0), 2.05, "open", side=1)]}, rng=rng)
    vest = (door_x - 1.4, dy + t, door_x + 1.4, dy + t + 2.0)
    items += _room(*vest, h, style, labels={"S": None}, rng=rng, name="vestibule")
    # desks in rows inside [2.2, wx − 2.2] × [2.0, dy − 2.0]: each desk with a chair on its +y
    # side and, on most, a monitor facing the chair
    x_lo, x_hi, y_lo, y_hi = 2.2, wx - 2.2, 2.0, dy - 2.0
    unit_depth = 0.8 + 0.75
    rows = max(1, min(2, int((y_hi - y_lo + 1.0) // (unit_depth + 1.0))))
    row_gap = (y_hi - y_lo - rows * unit_depth) / max(rows - 1, 1) if rows > 1 else 0.0
    desks = []
    for r in range(rows):
        y0 = y_lo + r * (unit_depth + row_gap)
        x = x_lo
        while True:
            dw, dd = rng.uniform(1.2, 1.8), rng.uniform(0.6, 0.8)
            if x + dw > x_hi:
                break
            height = rng.uniform(0.68, 0.78)
            cx, cy = x + dw / 2, y0 + dd / 2
            items.append(b.table((cx, cy), (dw, dd), height, 0.0, str(rng.choice(["wood", "wood-light"])), rng))
            if rng.uniform() < 0.7:
                items.append(b.monitor((cx + rng.uniform(-0.2, 0.2) * dw, cy - dd / 2 + 0.2), rng.uniform(19, 32), height, math.pi, rng))
            items.append(b.chair((cx + rng.uniform(-0.15, 0.15), y0 + dd + 0.3), -math.pi / 2 + rng.uniform(-0.4, 0.4), rng=rng))
            desks.append((cx, y0 + dd + 1.05))
            x += dw + rng.uniform(0.0, 0.9)
    # a window in the west wall (glass: no depth)
    wy = rng.uniform(1.5, dy - 3.5)
    items.append(b.window((0.0, wy + rng.uniform(1.2, 2.0)), (0.0, wy), rng=rng))
    # cabinets against the east and south walls, between the loop and the wall
    for _ in range(int(round(rng.integers(1, 3) * clutter))):
        if rng.uniform() < 0.5:
            c = (wx - 0.21, rng.uniform(1.8, dy - 1.8))
            size = (0.4, rng.uniform(0.5, 1.0), rng.uniform(0.7, 1.3))
        else:
            c = (rng.uniform(2.0, wx - 2.0), 0.21)
            size = (rng.uniform(0.5, 1.0), 0.4, rng.uniform(0.7, 1.3))
        items.append(b.cuboid(c, size, material="metal", rng=rng))
    items += _ceiling_and_floor([(-t, -t, wx + t, dy + t), (vest[0] - t, dy, vest[2] + t, vest[3] + t)], h, style, rng)
    m = 1.0
    start = (wx / 2 - 1.0, m)
    return Scene(
        "office",
        items,
        start=(*start, 0.0),
        paths={
            "straight": Path2D([start, (wx - 1.5, m)]),
            "turn": Path2D([start, (wx - m, m), (wx - m, dy - 1.5)]),
            "loop": _loop(m, m, wx - m, dy - m, start[0]),
        },
        destinations={
            "start": start,
            "door": (door_x, dy - 0.6),
            "vestibule": (door_x, dy + t + 1.0),
            "far-corner": (wx - m, dy - m),
            **{f"desk-{k + 1}": d for k, d in enumerate(desks)},
        },
    )


def doorway(rng: np.random.Generator, style: _Style, clutter: float) -> Scene:
    x1, x2, dy = rng.uniform(4.5, 6.0), rng.uniform(4.0, 5.5), rng.uniform(5.0, 7.0)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    y1 = rng.uniform(1.3, dy / 2 - 0.7)
    y2 = rng.uniform(dy / 2 + 0.7, dy - 1.3)
    w1, w2 = rng.uniform(0.76, 1.0), rng.uniform(0.76, 1.0)
    # dividing wall at x = x1 running +y (its left is −x): leaves swing into room B (side −1),
    # hinged on the side away from the other door
    divide = b.wall(
        (x1 + t / 2, 0.0),
        (x1 + t / 2, dy),
        h,
        t,
        style.wall(),
        [b.Door(y1, w1, rng.uniform(2.0, 2.1), "open", side=-1, hinge="start"),
         b.Door(y2, w2, rng.uniform(2.0, 2.1), str(rng.choice(["open", "none"])), side=-1, hinge="end")],
        "wall",
        rng,
        name="divide",
        extend=(False, False),
    )
    xb = x1 + t
    alcove_x = rng.uniform(1.2, x1 - 1.4)
    items = _room(0, 0, xb + x2, dy, h, style, rng=rng, doors={
        "S": [b.Door(alcove_x, rng.uniform(0.76, 1.0), 2.05, "ajar", math.radians(rng.uniform(25, 70)), side=-1)]
    })
    items += divide
    alcove = (alcove_x - 1.2, -t - 1.8, alcove_x + 1.2, -t)
    items += _room(*alcove, h, style, labels={"N": None}, rng=rng, name="alcove")
    # a little furniture in the corners away from the paths
    if clutter > 0:
        items.append(b.chair((xb + x2 - 0.5, 0.5), math.pi * 0.75, rng=rng))
        items.append(b.cuboid((0.35, dy - 0.35), (0.5, 0.5, rng.uniform(0.4, 0.9)), rng=rng))
    items += _ceiling_and_floor([(-t, -t, xb + x2 + t, dy + t), (alcove[0] - t, alcove[1] - t, alcove[2] + t, 0.0)], h, style, rng)
    start = (max(0.8, x1 / 2 - 0.8), y1)
    xr = xb + 1.35  # clear of the open door leaves (0.88 m into room B)
    return Scene(
        "doorway",
        items,
        start=(*start, 0.0),
        paths={
            "straight": Path2D([start, (xb + x2 - 1.0, y1)]),
            "turn": Path2D([start, (xr, y1), (xr, dy - 0.9)]),
            "loop": _loop(0.9, y1, xr, y2, start[0]),
        },
        destinations={"start": start, "room-b": (xb + x2 / 2, dy / 2), "door-1": (xr, y1), "door-2": (xr, y2)},
    )


def wall_ahead(rng: np.random.Generator, style: _Style, clutter: float) -> Scene:
    lx, dy = rng.uniform(5.0, 7.0), rng.uniform(4.0, 6.0)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    items = _room(0, 0, lx, dy, h, style, rng=rng)
    y0 = dy / 2 + rng.uniform(-0.4, 0.4)
    for _ in range(int(round(rng.integers(1, 3) * clutter))):
        if rng.uniform() < 0.5:
            items.append(b.cuboid((rng.uniform(1.5, lx - 1.5), dy - 0.17), (rng.uniform(0.3, 0.8), 0.3, rng.uniform(0.3, 1.0)), rng=rng))
        else:
            items.append(b.chair((rng.uniform(1.5, lx - 1.5), 0.35), math.pi / 2, rng=rng))
    items += _ceiling_and_floor([(-t, -t, lx + t, dy + t)], h, style, rng)
    stop = lx - rng.uniform(0.7, 1.0)
    start = (1.6, y0)
    return Scene(
        "wall-ahead",
        items,
        start=(*start, 0.0),
        paths={
            "straight": Path2D([start, (stop, y0)]),
            "turn": Path2D([start, (lx - 1.2, y0), (lx - 1.2, dy - 0.9)]),
            "loop": _loop(0.9, y0, lx - 1.0, dy - 0.9, start[0]),
        },
        destinations={"start": start, "wall": (stop, y0), "corner": (lx - 1.0, dy - 0.9)},
    )


def _stairs_scene(rng: np.random.Generator, style: _Style, clutter: float, up: bool) -> Scene:
    x1, dy = rng.uniform(5.0, 7.0), rng.uniform(4.5, 6.5)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    n = int(rng.integers(3, 13))
    riser, tread = rng.uniform(0.15, 0.20), rng.uniform(0.25, 0.35)
    ws = rng.uniform(0.9, 2.0)
    yc = rng.uniform(0.3 + ws / 2 + t, dy - 0.3 - ws / 2 - t)
    landing = 1.0
    length = (n - 1) * tread + landing
    top = n * riser + h if up else h
    z_low = 0.0 if up else -n * riser - b.SLAB
    items = _room(0, 0, x1, dy, h, style, labels={"E": None}, rng=rng)
    far = style.wall()
    ya, yb = yc - ws / 2, yc + ws / 2
    items += b.wall((x1 + t / 2, 0.0), (x1 + t / 2, ya), h, t, far, name="far-lower", extend=(True, False), rng=rng)
    items += b.wall((x1 + t / 2, yb), (x1 + t / 2, dy), h, t, far, name="far-upper", extend=(False, True), rng=rng)
    if up:  # bulkhead above the stairwell opening, up to the stairwell's ceiling
        items += b.wall((x1 + t / 2, ya), (x1 + t / 2, yb), top, t, far, name="bulkhead", rng=rng, z0=h, extend=(False, False))
    well = style.wall()
    xs = x1 + t
    items += b.wall((xs, ya - t / 2), (xs + length, ya - t / 2), top, t, well, name="well-right", z0=z_low, rng=rng)
    items += b.wall((xs, yb + t / 2), (xs + length, yb + t / 2), top, t, well, name="well-left", z0=z_low, rng=rng)
    items += b.wall((xs + length + t / 2, ya - t), (xs + length + t / 2, yb + t), top, t, well, name="well-end", z0=z_low, rng=rng)
    items += b.stairs((xs, yc), "+x", ws, n, riser, tread, up, landing, rng=rng)
    for _ in range(int(round(rng.integers(0, 3) * clutter))):
        items.append(b.cuboid((rng.uniform(1.5, x1 - 2.0), dy - 0.17), (rng.uniform(0.3, 0.7), 0.3, rng.uniform(0.3, 0.9)), rng=rng))
    items.append(b.floor([(-t, -t, xs, dy + t)], style.floor(), rng=rng))
    items.append(b.ceiling([(-t, -t, x1 + t, dy + t)], h, rng=rng))
    items.append(b.ceiling([(x1, ya - t, xs + length + t, yb + t)], top, rng=rng))
    stop = x1 - 0.55
    start = (0.8, yc)
    left = dy - yc > yc
    y_turn = dy - 0.8 if left else 0.8
    y_lo = min(yc, 1.0)
    return Scene(
        "stairs-up" if up else "stairs-down",
        items,
        start=(*start, 0.0),
        paths={
            "straight": Path2D([start, (stop, yc)]),
            "turn": Path2D([start, (x1 - 1.3, yc), (x1 - 1.3, y_turn)]),
            "loop": _loop(0.8, y_lo, x1 - 1.2, dy - 0.8, 2.0),
        },
        destinations={"start": start, "stairs": (stop, yc)},
    )


def stairs_up(rng, style, clutter) -> Scene:
    return _stairs_scene(rng, style, clutter, up=True)


def stairs_down(rng, style, clutter) -> Scene:
    return _stairs_scene(rng, style, clutter, up=False)


def cluttered(rng: np.random.Generator, style: _Style, clutter: float) -> Scene:
    wx, dy = rng.uniform(7.0, 10.0), rng.uniform(6.0, 8.0)
    h = rng.uniform(2.5, 3.0)
    t = THICKNESS
    items = _room(0, 0, wx, dy, h, style, rng=rng)
    m = 1.1
    placed: list[np.ndarray] = []

    def free(fp: np.ndarray, lo, hi) -> bool:
        if fp[:, 0].min() < lo[0] or fp[:, 0].max() > hi[0] or fp[:, 1].min() < lo[1] or fp[:, 1].max() > hi[1]:
            return False
        from shapely.geometry import Polygon

        poly = Polygon(fp).buffer(0.3)
        return not any(poly.intersects(Polygon(o)) for o in placed)

    inner_lo, inner_hi = (m + 0.7, m + 0.7), (wx - m - 0.7, dy - m - 0.7)
    n_items = int(round(rng.integers(6, 13) * clutter))
    for _ in range(n_items * 20):
        if len(placed) >= n_items:
            break
        kind = rng.choice(["box", "stack", "pillar", "chair", "table"], p=[0.35, 0.2, 0.15, 0.2, 0.1])
        c = (rng.uniform(inner_lo[0], inner_hi[0]), rng.uniform(inner_lo[1], inner_hi[1]))
        yaw = float(rng.uniform(-math.pi, math.pi)) if rng.uniform() < 0.5 else 0.0
        if kind in ("box", "stack"):
            s = rng.uniform(0.2, 1.0, 3)
            new = [b.cuboid(c, s, yaw, rng=rng)]
            if kind == "stack":
                s2 = np.minimum(s * rng.uniform(0.5, 1.0, 3), s)
                s2[2] = rng.uniform(0.2, 0.6)
                new.append(b.cuboid(c, s2, yaw, z0=s[2], rng=rng))
        elif kind == "pillar":
            new = [b.pillar(c, tuple(rng.uniform(0.3, 0.6, 2)), h, rng=rng)]
        elif kind == "chair":
            new = [b.chair(c, yaw, rng=rng)]
        else:
            new = [b.table(c, (rng.uniform(0.6, 1.2), rng.uniform(0.6, 0.9)), rng.uniform(0.68, 0.78), yaw, rng=rng)]
        fp = new[0].footprint()
        if free(fp, inner_lo, inner_hi):
            placed.append(fp)
            items += new
    # boxes against the walls, outside the loop
    for _ in range(int(round(rng.integers(2, 5) * clutter))):
        d = rng.uniform(0.2, 0.45)
        if rng.uniform() < 0.5:
            c, size = (rng.uniform(1.5, wx - 1.5), dy - d / 2 - 0.01), (rng.uniform(0.3, 1.0), d, rng.uniform(0.2, 1.0))
        else:
            c, size = (wx - d / 2 - 0.01, rng.uniform(1.5, dy - 1.5)), (d, rng.uniform(0.3, 1.0), rng.uniform(0.2, 1.0))
        fp = b.cuboid(c, size).footprint()
        if free(fp, (0, 0), (wx, dy)):
            placed.append(fp)
            items.append(b.cuboid(c, size, rng=rng))
    items += _ceiling_and_floor([(-t, -t, wx + t, dy + t)], h, style, rng)
    start = (wx / 2 - 1.0, m)
    return Scene(
        "cluttered",
        items,
        start=(*start, 0.0),
        paths={
            "straight": Path2D([start, (wx - m - 0.4, m)]),
            "turn": Path2D([start, (wx - m, m), (wx - m, dy - m - 0.4)]),
            "loop": _loop(m, m, wx - m, dy - m, start[0]),
        },
        destinations={"start": start, "far-corner": (wx - m, dy - m), "west": (m, dy / 2)},
    )


# the default head camera of the sim sensor (SimConfig's camera_height, pitch_deg; RGBD_INTRINSICS)
HEAD_HEIGHT_M = 1.65
BOTTOM_ROW_DEPRESSION_RAD = math.radians(15.0) + math.atan(240.0 / 525.0)  # the image's bottom row below horizontal
HALF_FOV_RAD = math.atan(320.0 / 525.0)  # half the horizontal field of view
SWAY_RAD = math.radians(4.0)  # margin of the view wedge for the head's yaw sway


def hidden_at_start(item: Item, start) -> bool:
    """Whether the obstacle ``item`` stands in the default head camera's horizontal view wedge
    at ``start`` (x, y, yaw; widened by 4°) and, where it does, entirely below the image's bottom
    row: a point u metres ahead (along the start's heading) at height z is in
    view when z ≥ h − u·tan β (h = 1.65 m, β = the bottom row's depression, 39.6°), at any lateral
    offset, since the bottom row's plane of sight contains the lateral direction. Items sunk into
    the floor (a stairwell) show as missing floor and are never hidden."""
    if item.role != "obstacle" or item.z_min < -1e-6:
        return False
    sx, sy, yaw = (float(v) for v in start)
    reach = HEAD_HEIGHT_M / math.tan(BOTTOM_ROW_DEPRESSION_RAD) + 0.5  # beyond it every height is in view
    half = HALF_FOV_RAD + SWAY_RAD
    fwd, left = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    far = reach / math.cos(half)
    wedge = Polygon([(sx, sy), (sx, sy) + far * (math.cos(half) * fwd - math.sin(half) * left),
                     (sx, sy) + far * (math.cos(half) * fwd + math.sin(half) * left)])
    part = wedge.intersection(Polygon(item.footprint()))
    if part.is_empty or part.area < 1e-6:
        return False
    ahead = float(((np.asarray(part.exterior.coords) - (sx, sy)) @ fwd).max())
    return item.z_max < HEAD_HEIGHT_M - ahead * math.tan(BOTTOM_ROW_DEPRESSION_RAD)


def clear_start_blind_zone(scene: Scene) -> Scene:
    """``scene`` without the obstacles :func:`hidden_at_start` (see the module docstring)."""
    keep = [item for item in scene.items if not hidden_at_start(item, scene.start)]
    return scene if len(keep) == len(scene.items) else dataclasses.replace(scene, items=keep)


BUILTIN_SCENES: dict[str, Callable[[np.random.Generator, _Style, float], Scene]] = {
    "corridor": corridor,
    "office": office,
    "doorway": doorway,
    "wall-ahead": wall_ahead,
    "stairs-up": stairs_up,
    "stairs-down": stairs_down,
    "cluttered": cluttered,
}


def build(name: str, seed: int = 0, feature_sparse: bool = False, clutter: float = 1.0,
          clear_start: bool = True) -> Scene:
    """The built-in scene ``name`` for ``seed``: dimensions, clutter (scaled by ``clutter``, 0 =
    none) and textures drawn from the seed; ``feature_sparse`` gives every wall a plain paint;
    the start's blind zone cleared (:func:`clear_start_blind_zone`) unless ``clear_start`` is
    false (the builder's scene as drawn)."""
    if name not in BUILTIN_SCENES:
        raise KeyError(f"unknown sim scene {name!r}; built-in: {', '.join(BUILTIN_SCENES)}")
    key = sum(ord(c) * 31**i for i, c in enumerate(name)) & 0xFFFFFFFF
    rng = np.random.default_rng([seed, key])
    scene = BUILTIN_SCENES[name](rng, _Style(rng, feature_sparse), clutter)
    return clear_start_blind_zone(scene) if clear_start else scene
