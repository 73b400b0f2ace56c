"""Per-class sites of the recogniser's scenes: the random dimensions of one object and its room
(``draw_*``), and the sim items built from them (``build_*``).

Every site is a room of the ``sim`` scene model (world = absolute frame, z up, floor at z = 0,
axis-aligned walls) with its main object in front of the room's far (+x) side, so that a camera
standing in the room looks roughly along +x (the sim's convention: the walker faces +x within
±30°). A site also says where the camera may stand and what it should look at (see
:class:`Site`); :mod:`.scenes_camera` draws the camera from that.

Dimension ranges are issue 7's (all metres): stairways with risers 0.15–0.20, treads 0.25–0.35,
3–12 steps, 0.9–2.0 wide, up or down; doorways 0.76–1.00 wide and 2.0–2.1 high, the leaf open
(90°) or ajar (20–70°), in a wall; hallways 1.2–2.5 wide; tables 0.68–0.78 high with top sides of
0.6–1.8; boxes with sides of 0.2–1.0, alone or stacked (2–3; half of the stacks of identical boxes, edges aligned); monitors of 19–32 inch on desks.
Ranges the issue leaves open are chosen here: rooms 3–7 m wide (the camera within 4 m of the far
wall, see :data:`FAR_WALL_M`), walls 2.5–3.0 m high and
0.10–0.15 m thick, the corridor's end wall 5–9 m ahead of its start, desks 1.0–1.8 × 0.6–0.9 m.

``dims`` holds the main object's drawn dimensions (what a test checks against the ranges),
``layout`` the room and placement; both are plain JSON-able dicts so a
:class:`~.scenes.SceneSpec` is a complete, reproducible description of its scene.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from navaid_plugins.sim import builders as b
from navaid_plugins.sim.scene import Box, Item

__all__ = ["Site", "ObjectPart", "DRAW", "BUILD", "RANGES", "WALL_MATERIALS", "FLOOR_MATERIALS"]

#: issue 7's ranges of the main objects' dimensions (m; inch for monitors; count for steps).
RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "stairway": {"riser": (0.15, 0.20), "tread": (0.25, 0.35), "steps": (3, 12), "width": (0.9, 2.0)},
    "doorway": {"width": (0.76, 1.00), "height": (2.0, 2.1)},
    "hallway": {"width": (1.2, 2.5)},
    "table": {"height": (0.68, 0.78), "top_length": (0.6, 1.8), "top_depth": (0.6, 1.8)},
    "parallelepiped": {"side": (0.2, 1.0), "count": (1, 3)},
    "monitor": {"inches": (19.0, 32.0), "desk_height": (0.68, 0.78)},
    "wall": {},
    "ground": {},
}

WALL_MATERIALS = ("plaster", "plain", "poster", "brick", "plaster-blue")
FLOOR_MATERIALS = ("tiles", "carpet", "concrete")
#: angle (deg) of an ajar door leaf from closed.
AJAR_DEG = (20.0, 70.0)
#: material of monitor screens. The sim builder's ``dark`` (IR reflectivity 0.04, meant for the
#: Kinect's dropouts on black surfaces) leaves the SR4000 model a screen amplitude so low that its
#: range noise is 5–25 cm (median absolute error at 1.2–2.8 m): no plane at all, whereas the
#: paper's SR4000 recognised monitors (Table II, 0.80–0.90). ``fabric`` (dark blue, IR 0.35) is the
#: darkest sim material the ToF model still measures to a few cm.
SCREEN_MATERIAL = "fabric"


@dataclass
class ObjectPart:
    """One ground-truth object of a site: its class, ``T_world_object`` (4×4; origin and axes
    documented per class in :mod:`.scenes`), ``extent`` (3,) m along the object's x, y, z axes,
    ``params`` (drawn dimensions) and the indices of its sim items."""

    cls: str
    T_world_object: np.ndarray
    extent: np.ndarray
    params: dict
    items: list[int]


@dataclass
class Site:
    """The sim items of a scene and where a camera may view it from.

    ``aim(rng)`` draws a point (x, y, z) m on the main object for the optical axis to look
    near; the camera's floor position must lie in ``region`` (x0, y0, x1, y1) and outside every
    ``keepout`` footprint ((4, 2) arrays, m) by 0.3 m; its horizontal distance to the aim point
    is drawn in ``distance`` (m) and its bearing (direction from camera to aim point, from +x)
    within ±``bearing_deg``. ``visible(camera_xyz, aim_xyz)`` rejects sight lines the site knows
    to be blocked (stair nosings, wall openings). Each ``cover`` group of boxes must cover its
    minimum fraction of the ToF image less the silhouettes of the ``occluders`` (boxes nearer
    than the cover groups wherever they overlap them in the image); a ``cover`` entry may name a
    third element, the outward normal (world) of the only faces that count (:data:`UP`: the
    upper face of a table top: the plane HLF-6 describes, not its 3 cm edge or its underside
    seen from a camera at or below the top's height). Each ``backdrop`` group of boxes must leave
    at least its fraction of the image uncovered (the object's outline against its surroundings
    is in view: a box stack's group is its boxes and the floor they stand on — a box face that
    fills the view but for the floor at its foot is, to any single frame, a wall, which meets the
    floor the same way).
    """

    items: list[Item]
    objects: list[ObjectPart]
    aim: Callable[[np.random.Generator], np.ndarray]
    region: tuple[float, float, float, float]
    distance: tuple[float, float]
    bearing_deg: float = 30.0
    keepout: list[np.ndarray] = field(default_factory=list)
    visible: Callable[[np.ndarray, np.ndarray], bool] = lambda cam, aim: True
    cover: list[tuple] = field(default_factory=list)
    occluders: list[Box] = field(default_factory=list)
    backdrop: list[tuple[list[Box], float]] = field(default_factory=list)

    def cover_groups(self) -> list[tuple[list[Box], float, np.ndarray | None]]:
        """``cover`` as (boxes, least fraction, face normal or None) triples."""
        return [(c[0], c[1], c[2] if len(c) > 2 else None) for c in self.cover]


#: outward normal (world) of upward faces.
UP = np.array([0.0, 0.0, 1.0])


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = (x, y, z)
    return T


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# -- the room common to every site ------------------------------------------------------------------
def _draw_room(rng: np.random.Generator, far_x: float, min_half_width: float = 1.5) -> dict:
    """A room whose far wall's inner face is at ``far_x``, 5.0–6.5 m deep, 3–7 m wide (at least
    2·``min_half_width``)."""
    return {
        "x0": far_x - _u(rng, 5.0, 6.5),
        "x1": far_x,
        "y0": -max(min_half_width, _u(rng, 1.5, 3.5)),
        "y1": max(min_half_width, _u(rng, 1.5, 3.5)),
        "height": _u(rng, 2.5, 3.0),
        "thickness": _u(rng, 0.10, 0.15),
        "wall_material": str(rng.choice(WALL_MATERIALS)),
        "floor_material": str(rng.choice(FLOOR_MATERIALS)),
        "uv_seed": int(rng.integers(0, 2**31)),
    }


def _room_items(room: dict, rng, doors=None, labels=None, name="room") -> list[Item]:
    """Floor, ceiling (of the wall material, unlabelled) and the four walls of ``room``."""
    x0, y0, x1, y1, t = room["x0"], room["y0"], room["x1"], room["y1"], room["thickness"]
    mat = room["wall_material"]
    items = b.room_walls(x0, y0, x1, y1, room["height"], t, lambda: mat, doors, labels, rng, name)
    items.append(b.floor([(x0 - t, y0 - t, x1 + t, y1 + t)], room["floor_material"], rng=rng, name=f"{name}-floor"))
    items.append(b.ceiling([(x0 - t, y0 - t, x1 + t, y1 + t)], room["height"], mat, rng=rng))
    return items


#: farthest the camera stands from the room's far wall (m), so that most of the view lies within
#: the SR4000's 5 m unambiguous range (farther surfaces wrap around, as on the real camera).
FAR_WALL_M = 4.0


def _region(room: dict, margin: float = 0.4, far: float = FAR_WALL_M) -> tuple[float, float, float, float]:
    """Where the camera may stand in ``room``: ``margin`` m from its walls, at most ``far`` m
    from its far wall."""
    return (max(room["x0"] + margin, room["x1"] - far), room["y0"] + margin, room["x1"] - margin, room["y1"] - margin)


def _rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _wall_part(room: dict, items: list[int]) -> ObjectPart:
    """The far wall as the ``wall`` object: origin at the middle of its inner face's foot, x
    into the wall (+x), extent (thickness, length, height)."""
    x1, y0, y1 = room["x1"], room["y0"], room["y1"]
    return ObjectPart("wall", _pose(x1, (y0 + y1) / 2, 0.0), np.array([room["thickness"], y1 - y0, room["height"]]), {}, items)


def _index(items: list[Item], name: str) -> list[int]:
    return [k for k, it in enumerate(items) if it.name == name]


def _boxes(items: list[Item], indices: list[int]) -> list[Box]:
    return [bx for k in indices for bx in items[k].boxes]


#: least image fraction (ToF view, less the site's occluders) of a main object's part group.
MIN_COVER = 0.03


# -- wall -------------------------------------------------------------------------------------------
def draw_wall(rng: np.random.Generator) -> tuple[dict, dict]:
    room = _draw_room(rng, _u(rng, 2.0, 4.0))
    return {}, {"room": room}


def build_wall(dims: dict, layout: dict, rng) -> Site:
    room = layout["room"]
    items = _room_items(room, rng)
    y0, y1 = room["y0"], room["y1"]

    def aim(g):
        return np.array([room["x1"], _u(g, y0 + 0.2, y1 - 0.2), _u(g, 0.1, 2.2)])

    far = _index(items, "room-E")
    return Site(items, [_wall_part(room, far)], aim, _region(room), (0.8, 4.0), 30.0, cover=[(_boxes(items, far), 0.15)])


# -- ground -----------------------------------------------------------------------------------------
def draw_ground(rng: np.random.Generator) -> tuple[dict, dict]:
    room = _draw_room(rng, _u(rng, 3.0, 5.0))
    return {}, {"room": room}


def build_ground(dims: dict, layout: dict, rng) -> Site:
    room = layout["room"]
    items = _room_items(room, rng)
    x0, y0, x1, y1 = room["x0"], room["y0"], room["x1"], room["y1"]

    def aim(g):
        return np.array([_u(g, x0 + 1.0, x1 - 0.3), _u(g, y0 + 0.3, y1 - 0.3), 0.0])

    floor = ObjectPart("ground", _pose((x0 + x1) / 2, (y0 + y1) / 2, 0.0), np.array([x1 - x0, y1 - y0, 0.0]), {}, _index(items, "room-floor"))
    return Site(items, [floor], aim, _region(room), (1.0, 4.0), 30.0, cover=[(_boxes(items, floor.items), 0.15)])


# -- table ------------------------------------------------------------------------------------------
def draw_table(rng: np.random.Generator) -> tuple[dict, dict]:
    length = _u(rng, 0.6, 1.8)
    depth = _u(rng, 0.6, length)
    dims = {"height": _u(rng, 0.68, 0.78), "top_length": length, "top_depth": depth}
    turned = bool(rng.uniform() < 0.5)  # long side along x instead of y
    sx, sy = (length, depth) if turned else (depth, length)
    room = _draw_room(rng, _u(rng, 2.5, 4.0), min_half_width=sy / 2 + 0.8)
    cx = room["x1"] - _u(rng, 0.3, 1.2) - sx / 2
    cy = _u(rng, room["y0"] + 0.4 + sy / 2, room["y1"] - 0.4 - sy / 2)
    return dims, {"room": room, "center": [cx, cy], "turned": turned, "material": str(rng.choice(["wood", "wood-light"]))}


def build_table(dims: dict, layout: dict, rng) -> Site:
    room = layout["room"]
    items = _room_items(room, rng)
    cx, cy = layout["center"]
    h, L, D = dims["height"], dims["top_length"], dims["top_depth"]
    sx, sy = (L, D) if layout["turned"] else (D, L)
    items.append(b.table((cx, cy), (sx, sy), h, 0.0, layout["material"], rng=rng))

    def aim(g):
        return np.array([_u(g, cx - sx / 2, cx + sx / 2), _u(g, cy - sy / 2, cy + sy / 2), _u(g, 0.3, h)])

    part = ObjectPart("table", _pose(cx, cy, h), np.array([sx, sy, h]), dict(dims), [len(items) - 1])
    fp = _rect(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)
    return Site(items, [part, _wall_part(room, _index(items, "room-E"))], aim, _region(room), (1.0, 3.5), 30.0, [fp],
                cover=[(items[-1].boxes[:1], MIN_COVER, UP)])  # the top's upper face (the sim table's first box)


# -- monitor on a desk ------------------------------------------------------------------------------
def draw_monitor(rng: np.random.Generator) -> tuple[dict, dict]:
    dims = {"inches": _u(rng, 19.0, 32.0), "desk_height": _u(rng, 0.68, 0.78)}
    desk_w, desk_d = _u(rng, 1.0, 1.8), _u(rng, 0.6, 0.9)
    room = _draw_room(rng, _u(rng, 2.5, 4.0), min_half_width=desk_w / 2 + 0.8)
    gap = _u(rng, 0.0, 0.3) + 0.01
    cx = room["x1"] - gap - desk_d / 2
    cy = _u(rng, room["y0"] + 0.4 + desk_w / 2, room["y1"] - 0.4 - desk_w / 2)
    diag = dims["inches"] * 0.0254
    mon_w = diag * 16 / math.hypot(16, 9)
    slack = max(0.0, desk_w / 2 - mon_w / 2 - 0.05)
    return dims, {
        "room": room,
        "desk": {"center": [cx, cy], "width": desk_w, "depth": desk_d, "material": str(rng.choice(["wood", "wood-light"]))},
        "monitor": {"x": cx + desk_d / 2 - _u(rng, 0.15, 0.3), "y": cy + _u(rng, -slack, slack), "yaw_deg": _u(rng, -15.0, 15.0)},
    }


def build_monitor(dims: dict, layout: dict, rng) -> Site:
    room = layout["room"]
    items = _room_items(room, rng)
    desk, mon = layout["desk"], layout["monitor"]
    cx, cy = desk["center"]
    h = dims["desk_height"]
    items.append(b.table((cx, cy), (desk["depth"], desk["width"]), h, 0.0, desk["material"], rng=rng))
    desk_item = len(items) - 1
    # sim monitor: screen faces (sin yaw, −cos yaw); yaw = −90° faces −x, towards the room
    yaw = -math.pi / 2 + math.radians(mon["yaw_deg"])
    monitor = b.monitor((mon["x"], mon["y"]), dims["inches"], h, yaw, rng=rng)
    monitor.boxes = [dataclasses.replace(bx, material=SCREEN_MATERIAL) if bx.material == "dark" else bx for bx in monitor.boxes]
    items.append(monitor)
    diag = dims["inches"] * 0.0254
    w, hh = diag * 16 / math.hypot(16, 9), diag * 9 / math.hypot(16, 9)
    z_screen = h + 0.12 + hh / 2

    def aim(g):
        s = _u(g, -w / 2, w / 2)
        return np.array([mon["x"] - s * math.sin(math.radians(mon["yaw_deg"])), mon["y"] + s * math.cos(math.radians(mon["yaw_deg"])),
                         _u(g, h - 0.1, z_screen + hh / 2)])

    # monitor object: origin at the screen centre, x out of the screen (towards the viewer), y along its width
    screen = ObjectPart("monitor", _pose(mon["x"], mon["y"], z_screen, math.pi + math.radians(mon["yaw_deg"])),
                        np.array([0.045, w, hh]), dict(dims), [len(items) - 1])
    table = ObjectPart("table", _pose(cx, cy, h), np.array([desk["depth"], desk["width"], h]),
                       {"height": h, "top_length": desk["width"], "top_depth": desk["depth"]}, [desk_item])
    fp = _rect(cx - desk["depth"] / 2, cy - desk["width"] / 2, cx + desk["depth"] / 2, cy + desk["width"] / 2)
    return Site(items, [screen, table, _wall_part(room, _index(items, "room-E"))], aim, _region(room), (1.0, 3.0), 25.0, [fp],
                cover=[(items[-1].boxes, MIN_COVER / 2), (items[desk_item].boxes[:1], MIN_COVER, UP)])


# -- boxes ------------------------------------------------------------------------------------------
def draw_parallelepiped(rng: np.random.Generator) -> tuple[dict, dict]:
    count = 1 if rng.uniform() < 0.5 else int(rng.integers(2, 4))
    flush = count > 1 and rng.uniform() < 0.5  # a stack of identical boxes, edges aligned (moving boxes)
    boxes = []
    z = 0.0
    yaw = _u(rng, -45.0, 45.0)
    dx = dy = 0.0
    for k in range(count):
        size = list(boxes[0]["size"]) if flush and k else [_u(rng, 0.2, 1.0) for _ in range(3)]
        if k and z + size[2] > 2.0:
            break
        if k and not flush:  # resting on the box below, its centre within the middle half of that box's top
            lo = boxes[-1]
            dx = lo["dx"] + _u(rng, -0.25, 0.25) * lo["size"][0]
            dy = lo["dy"] + _u(rng, -0.25, 0.25) * lo["size"][1]
            yaw = lo["yaw_deg"] + _u(rng, -20.0, 20.0)
        boxes.append({"size": size, "z0": z, "dx": dx, "dy": dy, "yaw_deg": yaw})
        z += size[2]
    # radius (m) of the stack's footprint about the bottom box's centre, plus 5 cm
    reach = max(math.hypot(bx["dx"], bx["dy"]) + 0.5 * math.hypot(*bx["size"][:2]) for bx in boxes) + 0.05
    room = _draw_room(rng, _u(rng, 2.5, 4.0), min_half_width=reach + 0.6)
    cx = room["x1"] - _u(rng, 0.05, 1.2) - reach
    cy = _u(rng, room["y0"] + reach + 0.1, room["y1"] - reach - 0.1)
    dims = {"count": len(boxes), "sides": [bx["size"] for bx in boxes], "stacked": len(boxes) > 1, "flush": flush and len(boxes) > 1}
    return dims, {"room": room, "center": [cx, cy], "boxes": boxes}


def build_parallelepiped(dims: dict, layout: dict, rng) -> Site:
    room = layout["room"]
    items = _room_items(room, rng)
    cx, cy = layout["center"]
    parts = []
    for bx in layout["boxes"]:
        x, y = cx + bx["dx"], cy + bx["dy"]
        yaw = math.radians(bx["yaw_deg"])
        items.append(b.cuboid((x, y), tuple(bx["size"]), yaw, bx["z0"], rng=rng))
        parts.append(ObjectPart("parallelepiped", _pose(x, y, bx["z0"] + bx["size"][2] / 2, yaw), np.array(bx["size"]),
                                {"size": list(bx["size"]), "z0": bx["z0"]}, [len(items) - 1]))
    footprints = [bx.footprint() for bx in _boxes(items, [k for p in parts for k in p.items])]

    def aim(g):
        bx = layout["boxes"][int(g.integers(len(layout["boxes"])))]
        return np.array([cx + bx["dx"], cy + bx["dy"], bx["z0"] + _u(g, 0.2, 0.8) * bx["size"][2]])

    boxes = _boxes(items, [k for p in parts for k in p.items])
    # the stack is seen against the room (walls, the space above it), not only against the floor
    # it stands on, whose edge with a face every wall shares
    return Site(items, [*parts, _wall_part(room, _index(items, "room-E"))], aim, _region(room), (0.8, 3.5), 30.0, footprints,
                cover=[(boxes, MIN_COVER)], backdrop=[(boxes + _boxes(items, _index(items, "room-floor")), MIN_COVER)])


# -- doorway ----------------------------------------------------------------------------------------
def draw_doorway(rng: np.random.Generator) -> tuple[dict, dict]:
    dims = {
        "width": _u(rng, 0.76, 1.00),
        "height": _u(rng, 2.0, 2.1),
        "leaf": str(rng.choice(["open", "ajar"])),
        "ajar_deg": _u(rng, *AJAR_DEG),
        "side": int(rng.choice([-1, 1])),
        "hinge": str(rng.choice(["start", "end"])),
    }
    room = _draw_room(rng, _u(rng, 2.5, 4.5), min_half_width=dims["width"] / 2 + 1.0)
    span = room["y1"] - room["y0"]
    at = _u(rng, dims["width"] / 2 + 0.6, span - dims["width"] / 2 - 0.6)
    beyond = {
        "depth": _u(rng, 1.0, 3.0),
        "wall_material": str(rng.choice(WALL_MATERIALS)),
    }
    return dims, {"room": room, "at": at, "beyond": beyond}


def build_doorway(dims: dict, layout: dict, rng) -> Site:
    """The doorway is the whole wall the opening is cut in (both its pieces beside the opening,
    the lintel above, the jambs' faces): the room's far (E) wall, labelled ``doorway``; the door
    leaf is unlabelled (id 0); beyond the opening a second room (ground, ``wall`` walls)."""
    room = layout["room"]
    t = room["thickness"]
    door = b.Door(layout["at"], dims["width"], dims["height"], dims["leaf"], math.radians(dims["ajar_deg"]), dims["side"], dims["hinge"])
    items = _room_items(room, rng, doors={"E": [door]}, labels={"E": "doorway"})
    for k, it in enumerate(items):
        if it.name == "room-E-door-leaf":
            items[k] = Item(None, it.role, it.boxes, it.name, it.uv_offset)
    nxt = dict(room, x0=room["x1"] + t, x1=room["x1"] + t + layout["beyond"]["depth"], wall_material=layout["beyond"]["wall_material"])
    items += _room_items(nxt, rng, labels={"W": None}, name="beyond")
    y_d = room["y0"] + layout["at"]
    w = dims["width"]
    x1 = room["x1"]

    def aim(g):
        return np.array([x1, y_d + _u(g, -0.4 * w, 0.4 * w), _u(g, 0.0, 1.8)])

    wall_ids = [k for k, it in enumerate(items) if it.name in ("room-E", "room-E-doorway")]
    part = ObjectPart("doorway", _pose(x1 + t / 2, y_d, dims["height"] / 2), np.array([t, w, dims["height"]]), dict(dims), wall_ids)
    keep, occluders = [], []
    if dims["side"] == 1:  # the leaf swings into the camera's room, in front of the wall's pieces
        keep.append(_rect(x1 - w, y_d - w / 2, x1, y_d + w / 2))
        occluders = _boxes(items, _index(items, "room-E-door-leaf"))
    pieces = [bx for bx in _boxes(items, wall_ids) if bx.z_min < dims["height"]]
    sides = [[bx for bx in pieces if bx.center[1] < y_d], [bx for bx in pieces if bx.center[1] > y_d]]
    return Site(items, [part], aim, _region(room, far=3.8), (1.0, 3.8), 30.0, keep, cover=[(side, MIN_COVER) for side in sides],
                occluders=occluders)


# -- hallway ----------------------------------------------------------------------------------------
def draw_hallway(rng: np.random.Generator) -> tuple[dict, dict]:
    w = _u(rng, 1.2, 2.5)
    y_c = _u(rng, -0.5, 0.5)
    room = {
        "x0": -1.0,
        "x1": _u(rng, 5.0, 9.0),
        "y0": y_c - w / 2,
        "y1": y_c + w / 2,
        "height": _u(rng, 2.5, 3.0),
        "thickness": _u(rng, 0.10, 0.15),
        "wall_material": str(rng.choice(WALL_MATERIALS)),
        "floor_material": str(rng.choice(FLOOR_MATERIALS)),
        "uv_seed": int(rng.integers(0, 2**31)),
    }
    return {"width": w}, {"room": room}


def build_hallway(dims: dict, layout: dict, rng) -> Site:
    """The hallway is its two parallel facing side walls (labelled ``hallway``); its end walls
    are ``wall``."""
    room = layout["room"]
    items = _room_items(room, rng, labels={"S": "hallway", "N": "hallway"})
    x0, y0, x1, y1 = room["x0"], room["y0"], room["x1"], room["y1"]
    w = y1 - y0

    def aim(g):
        return np.array([_u(g, x0 + 2.5, x1 - 0.5), _u(g, y0 + w / 4, y1 - w / 4), _u(g, 0.0, 1.5)])

    part = ObjectPart("hallway", _pose((x0 + x1) / 2, (y0 + y1) / 2, room["height"] / 2), np.array([x1 - x0, w, room["height"]]),
                      dict(dims), [k for k, it in enumerate(items) if it.name in ("room-S", "room-N")])
    region = (x0 + 0.4, y0 + 0.3, x1 - 1.5, y1 - 0.3)
    cover = [(_boxes(items, _index(items, side)), MIN_COVER) for side in ("room-S", "room-N")]
    return Site(items, [part], aim, region, (2.0, 5.0), 10.0, cover=cover)


# -- stairway ---------------------------------------------------------------------------------------
def draw_stairway(rng: np.random.Generator) -> tuple[dict, dict]:
    dims = {
        "steps": int(rng.integers(3, 13)),
        "riser": _u(rng, 0.15, 0.20),
        "tread": _u(rng, 0.25, 0.35),
        "width": _u(rng, 0.9, 2.0),
        "up": bool(rng.uniform() < 0.5),
    }
    room = _draw_room(rng, _u(rng, 2.0, 3.5))
    ws = dims["width"]
    room["y0"] = -ws / 2 - _u(rng, 0.5, 3.0)
    room["y1"] = ws / 2 + _u(rng, 0.5, 3.0)
    return dims, {"room": room, "landing": 1.0, "well_material": str(rng.choice(WALL_MATERIALS))}


def build_stairway(dims: dict, layout: dict, rng) -> Site:
    """The stairway is the flight's risers and treads (and the top landing, the last tread, for
    stairs up), one ``stairway`` item; the stairwell's side and end walls and the wall the well
    opens in are ``wall``; for stairs down the lower landing is ``ground``."""
    room = layout["room"]
    t, h = room["thickness"], room["height"]
    x0, y0, x1, y1 = room["x0"], room["y0"], room["x1"], room["y1"]
    n, r, tr, ws, up = dims["steps"], dims["riser"], dims["tread"], dims["width"], dims["up"]
    landing = layout["landing"]
    mat, well = room["wall_material"], layout["well_material"]
    length = (n - 1) * tr + landing
    top = n * r + h if up else h
    z_low = 0.0 if up else -n * r - b.SLAB
    ya, yb = -ws / 2, ws / 2
    xs = x1 + t  # first riser (up) / floor edge (down)
    items = b.room_walls(x0, y0, x1, y1, h, t, lambda: mat, labels={"E": None}, rng=rng)
    items += b.wall((x1 + t / 2, y0 - t), (x1 + t / 2, ya), h, t, mat, name="far-lower", extend=(False, False), rng=rng)
    items += b.wall((x1 + t / 2, yb), (x1 + t / 2, y1 + t), h, t, mat, name="far-upper", extend=(False, False), rng=rng)
    if up:
        items += b.wall((x1 + t / 2, ya), (x1 + t / 2, yb), top, t, mat, name="bulkhead", rng=rng, z0=h, extend=(False, False))
    items += b.wall((xs, ya - t / 2), (xs + length, ya - t / 2), top, t, well, name="well-right", z0=z_low, rng=rng)
    items += b.wall((xs, yb + t / 2), (xs + length, yb + t / 2), top, t, well, name="well-left", z0=z_low, rng=rng)
    items += b.wall((xs + length + t / 2, ya - t), (xs + length + t / 2, yb + t), top, t, well, name="well-end", z0=z_low, rng=rng)
    first = len(items)
    items += b.stairs((xs, 0.0), "+x", ws, n, r, tr, up, landing, rng=rng)
    items.append(b.floor([(x0 - t, y0 - t, xs, y1 + t)], room["floor_material"], rng=rng, name="room-floor"))
    items.append(b.ceiling([(x0 - t, y0 - t, x1 + t, y1 + t)], h, mat, rng=rng))
    items.append(b.ceiling([(x1, ya - t, xs + length + t, yb + t)], top, well, rng=rng))
    shown = min(n - 1, 4)

    if up:
        def aim(g):
            return np.array([_u(g, xs, xs + shown * tr), _u(g, 0.8 * ya, 0.8 * yb), _u(g, 0.0, min(n, 5) * r)])
    else:
        def aim(g):
            k = int(g.integers(1, min(n - 1, 3) + 1))
            return np.array([_u(g, xs + (k - 0.9) * tr, xs + (k - 0.1) * tr), _u(g, 0.8 * ya, 0.8 * yb), -k * r])

    def visible(cam: np.ndarray, target: np.ndarray) -> bool:
        d = target - cam
        if d[0] <= 0:
            return False
        # through the opening in the far wall (its near face, with 5 cm to spare)
        for x in (x1, xs):
            s = (x - cam[0]) / d[0]
            y = cam[1] + s * d[1]
            if not (ya + 0.05 <= y <= yb - 0.05):
                return False
        if not up:  # above the floor edge and every nosing before the target
            for j in range(int(math.floor((target[0] - xs) / tr)) + 1):
                xn, zn = xs + j * tr, -j * r
                s = (xn - cam[0]) / d[0]
                if 0 < s < 1 and cam[2] + s * d[2] < zn + 0.02:
                    return False
        return True

    stair_ids = [k for k in range(first, len(items)) if items[k].label == "stairway"]
    rise = n * r
    part = ObjectPart("stairway", _pose(xs, 0.0, 0.0), np.array([length, ws, rise if up else -rise]), dict(dims), stair_ids)
    region = (x0 + 0.4, y0 + 0.4, x1 - 0.3, y1 - 0.4)
    # stairs down: closer, since the floor edge hides the lower steps (the cover test ignores that)
    dist = (0.8, 4.0) if up else (0.4, 2.2)
    return Site(items, [part], aim, region, dist, 25.0, [], visible, [(_boxes(items, stair_ids), 4 / 3 * MIN_COVER)])


DRAW: dict[str, Callable[[np.random.Generator], tuple[dict, dict]]] = {
    "ground": draw_ground,
    "wall": draw_wall,
    "doorway": draw_doorway,
    "hallway": draw_hallway,
    "stairway": draw_stairway,
    "table": draw_table,
    "monitor": draw_monitor,
    "parallelepiped": draw_parallelepiped,
}
BUILD: dict[str, Callable[[dict, dict, np.random.Generator], Site]] = {
    "ground": build_ground,
    "wall": build_wall,
    "doorway": build_doorway,
    "hallway": build_hallway,
    "stairway": build_stairway,
    "table": build_table,
    "monitor": build_monitor,
    "parallelepiped": build_parallelepiped,
}
