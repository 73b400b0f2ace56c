"""Sim scenes as YAML files: :func:`load_scene` reads one, :func:`dump_scene` writes any scene
(built-in ones included) as exact ``raw`` items.

Format (lengths in metres, angles in degrees; any number may instead be ``{uniform: [lo, hi]}``,
drawn from the sensor's seed, so one file describes a family of scenes)::

    name: my-room
    start: [1.0, 2.0, 0]              # x, y, yaw (deg); the walker faces +x within ±30°
    clearance_height: 1.9             # boxes starting above it (lintels) do not block walking
    items:
      - {type: room, bounds: [0, 0, 6, 5], height: 2.7, material: poster, floor: tiles,
         ceiling: true, doors: {N: [{at: 2.0, width: 0.9, leaf: open}]}, labels: {E: hallway}}
      - {type: wall, from: [0, 0], to: [4, 0], height: 2.7, thickness: 0.12, material: brick,
         label: wall, doors: [{at: 1.5, width: 0.9, height: 2.05, leaf: ajar, ajar_deg: 40,
         side: 1, hinge: start}]}
      - {type: floor, rects: [[0, 0, 6, 5]], material: tiles, z: 0}
      - {type: ceiling, rects: [[0, 0, 6, 5]], z: 2.7}
      - {type: table, center: [3, 2], size: [1.4, 0.7], height: 0.74, yaw_deg: 0, monitor_inches: 24}
      - {type: chair, center: [3, 2.6], yaw_deg: -90}
      - {type: box, center: [1, 4], size: [0.5, 0.4, 0.6], yaw_deg: 20, z0: 0}
      - {type: pillar, center: [5, 1], size: [0.4, 0.4], height: 2.7}
      - {type: window, from: [0, 3.5], to: [0, 2.0], z0: 0.9, z1: 2.1}   # glass, on the W face
      - {type: stairs, start: [6, 2.5], direction: +x, width: 1.2, steps: 6, riser: 0.17,
         tread: 0.3, up: true, landing: 1.0}
      - {type: raw, label: table, role: obstacle, boxes: [{center: [x, y, z], size: [sx, sy, sz],
         yaw_deg: 0, material: wood}]}
    paths:
      straight: [[1, 2], [4, 2]]
      loop: {points: [[2, 1], [5, 1], [5, 4], [1, 4], [1, 1]], closed: true}
    destinations: {door: [2.0, 4.5]}

Room sides: S (y = y0), E (x = x1), N (y = y1), W (x = x0); the inner wall faces lie on the
bounds; door ``at`` is measured from x0 (S, N) or y0 (E, W); ``labels: {side: null}`` leaves a
side open.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import builders as b
from .scene import Box, Item, Path2D, Scene

__all__ = ["load_scene", "scene_from_dict", "dump_scene"]


def _resolve(value: Any, rng: np.random.Generator) -> Any:
    if isinstance(value, dict):
        if set(value) == {"uniform"}:
            lo, hi = value["uniform"]
            return float(rng.uniform(lo, hi))
        return {k: _resolve(v, rng) for k, v in value.items()}
    if isinstance(value, list):
        return [_resolve(v, rng) for v in value]
    return value


def _door(d: dict) -> b.Door:
    return b.Door(
        at=float(d["at"]),
        width=float(d.get("width", 0.9)),
        height=float(d.get("height", 2.05)),
        leaf=str(d.get("leaf", "open")),
        ajar=math.radians(float(d.get("ajar_deg", 60))),
        side=int(d.get("side", 1)),
        hinge=str(d.get("hinge", "start")),
    )


def _room(spec: dict, rng) -> list[Item]:
    x0, y0, x1, y1 = (float(v) for v in spec["bounds"])
    height = float(spec.get("height", 2.7))
    t = float(spec.get("thickness", 0.12))
    material = spec.get("material", "plaster")
    doors = {side: [_door(d) for d in ds] for side, ds in (spec.get("doors") or {}).items()}
    items = b.room_walls(x0, y0, x1, y1, height, t, lambda: material, doors, spec.get("labels"), rng)
    if spec.get("floor"):
        items.append(b.floor([(x0 - t, y0 - t, x1 + t, y1 + t)], spec["floor"], rng=rng))
    if spec.get("ceiling", True):
        items.append(b.ceiling([(x0 - t, y0 - t, x1 + t, y1 + t)], height, rng=rng))
    return items


def _item(spec: dict, rng) -> list[Item]:
    kind = spec["type"]
    yaw = math.radians(float(spec.get("yaw_deg", 0.0)))
    if kind == "room":
        return _room(spec, rng)
    if kind == "wall":
        return b.wall(
            spec["from"], spec["to"], float(spec.get("height", 2.7)), float(spec.get("thickness", 0.12)),
            spec.get("material", "plaster"), [_door(d) for d in spec.get("doors", [])], spec.get("label", "wall"),
            rng, z0=float(spec.get("z0", 0.0)),
        )
    if kind == "floor":
        return [b.floor([tuple(r) for r in spec["rects"]], spec.get("material", "tiles"), float(spec.get("z", 0.0)), rng)]
    if kind == "ceiling":
        return [b.ceiling([tuple(r) for r in spec["rects"]], float(spec["z"]), spec.get("material", "ceiling"), rng)]
    if kind == "table":
        height = float(spec.get("height", 0.74))
        items = [b.table(spec["center"], spec["size"], height, yaw, spec.get("material", "wood"), rng)]
        if spec.get("monitor_inches"):
            items.append(b.monitor(spec["center"], float(spec["monitor_inches"]), height, yaw, rng))
        return items
    if kind == "monitor":
        return [b.monitor(spec["center"], float(spec.get("inches", 24)), float(spec["desk_height"]), yaw, rng)]
    if kind == "chair":
        return [b.chair(spec["center"], yaw, float(spec.get("seat", 0.45)), spec.get("material", "fabric"), rng)]
    if kind == "box":
        return [b.cuboid(spec["center"], spec["size"], yaw, float(spec.get("z0", 0.0)), spec.get("material", "cardboard"), rng)]
    if kind == "pillar":
        return [b.pillar(spec["center"], spec.get("size", (0.4, 0.4)), float(spec.get("height", 2.7)), spec.get("material", "concrete"), rng)]
    if kind == "window":
        return [b.window(spec["from"], spec["to"], float(spec.get("z0", 0.9)), float(spec.get("z1", 2.1)), rng)]
    if kind == "stairs":
        return b.stairs(
            spec["start"], spec.get("direction", "+x"), float(spec.get("width", 1.2)), int(spec["steps"]),
            float(spec.get("riser", 0.17)), float(spec.get("tread", 0.3)), bool(spec.get("up", True)),
            float(spec.get("landing", 1.0)), spec.get("material", "concrete"), rng,
        )
    if kind == "raw":
        boxes = [
            Box(tuple(bx["center"]), tuple(bx["size"]), math.radians(float(bx.get("yaw_deg", 0.0))), bx.get("material", "plaster"))
            for bx in spec["boxes"]
        ]
        return [Item(spec.get("label"), spec.get("role", "obstacle"), boxes, spec.get("name", ""),
                     tuple(spec.get("uv_offset", (0.0, 0.0))), bool(spec.get("footprint_each", False)))]
    raise ValueError(f"unknown scene item type {kind!r} (room, wall, floor, ceiling, table, monitor, chair, box, pillar, window, stairs, raw)")


def scene_from_dict(data: dict, seed: int = 0, source: str = "<dict>") -> Scene:
    """Build a scene from its YAML data; ``{uniform: [lo, hi]}`` values are drawn from ``seed``."""
    rng = np.random.default_rng([seed, 0x5CE7E])
    data = _resolve(data, rng)
    try:
        items: list[Item] = []
        for spec in data.get("items", []):
            items += _item(spec, rng)
        paths = {}
        for name, p in (data.get("paths") or {}).items():
            paths[name] = Path2D(p["points"], bool(p.get("closed", False))) if isinstance(p, dict) else Path2D(p)
        start = data.get("start", [0.0, 0.0, 0.0])
        return Scene(
            name=str(data.get("name", Path(source).stem)),
            items=items,
            start=(float(start[0]), float(start[1]), math.radians(float(start[2]) if len(start) > 2 else 0.0)),
            paths=paths,
            destinations={k: (float(v[0]), float(v[1])) for k, v in (data.get("destinations") or {}).items()},
            clearance_height=float(data.get("clearance_height", 1.9)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: bad sim scene: {exc}") from exc


def load_scene(path: str | Path, seed: int = 0) -> Scene:
    """Read a scene YAML file (see the module docstring)."""
    path = Path(path)
    with path.open() as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a sim scene file holds a mapping (name, items, paths, ...)")
    return scene_from_dict(data, seed, str(path))


def dump_scene(scene: Scene) -> dict:
    """The scene as YAML-ready data with exact ``raw`` items (loads back to the same scene)."""

    def num(x) -> float:
        return float(round(float(x), 9))

    items = []
    for item in scene.items:
        items.append({
            "type": "raw",
            "label": item.label,
            "role": item.role,
            "name": item.name,
            "uv_offset": [num(v) for v in item.uv_offset],
            "footprint_each": item.footprint_each,
            "boxes": [
                {"center": [num(v) for v in bx.center], "size": [num(v) for v in bx.size],
                 "yaw_deg": num(math.degrees(bx.yaw)), "material": bx.material}
                for bx in item.boxes
            ],
        })
    return {
        "name": scene.name,
        "start": [num(scene.start[0]), num(scene.start[1]), num(math.degrees(scene.start[2]))],
        "clearance_height": num(scene.clearance_height),
        "items": items,
        "paths": {k: {"points": [[num(x), num(y)] for x, y in p.points], "closed": p.closed} for k, p in scene.paths.items()},
        "destinations": {k: [num(v[0]), num(v[1])] for k, v in scene.destinations.items()},
    }
