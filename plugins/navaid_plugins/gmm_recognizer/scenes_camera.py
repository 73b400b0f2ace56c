"""The camera of a recogniser scene: on a cane (0.6–1.0 m above the ground) or on the head
(1.5–1.8 m), pitched 0–40° down, no roll, looking at the site's main object.

Drawing (all from one generator, so a view is reproducible): the mount (cane or head, even odds),
the height and the pitch uniformly over their ranges; then an aim point on the object
(:attr:`Site.aim`), a bearing within ±``Site.bearing_deg`` of +x and a horizontal distance in
``Site.distance`` such that the aim point lies within :data:`AIM_FRACTION` of the ToF camera's
vertical half field of view (17.3°, the narrower of the two modes) of the optical axis; the camera
stands at the aim point minus that distance along the bearing, inside the site's region and 0.3 m
clear of its keep-out footprints, with a sight line the site accepts; the yaw is the bearing
± 5°; and every group of the site's ``cover`` boxes (e.g. each side of a doorway's opening, each
wall of a hallway) must cover its minimum fraction of the ToF image (:func:`coverage`: the union
of the projected faces that face the camera, less the silhouettes of the site's occluders: a
door leaf swung into the camera's room hides the side of the opening behind it; a group may
count only its faces of one orientation, e.g. a table top's upper face; only the parts of the
faces in :data:`MEASURED_DEPTH_M` seen within :data:`MEASURED_INCIDENCE_DEG` of their normal count:
nearer the ToF saturates, farther or more grazing it measures noise), and every group of
its ``backdrop`` boxes must leave its fraction of the image to other surfaces (a box stack
that fills the whole view but for the floor at its foot shows none of its outline). Aim points, distances and
bearings that fail are drawn again (the height and pitch too after every 10 failed aim points),
so the height and pitch cover their whole ranges.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import Point, Polygon

from navaid import Intrinsics
from navaid_plugins.sim.scene import Box
from navaid_plugins.sim.sensor import TOF_INTRINSICS
from navaid_plugins.sim.trajectory import Head

from .scenes_sites import Site

__all__ = ["MOUNTS", "PITCH_DEG", "AIM_FRACTION", "draw_camera", "camera_pose", "distance_interval", "coverage"]

#: camera height ranges (m) above the ground per mount.
MOUNTS = {"cane": (0.6, 1.0), "head": (1.5, 1.8)}
#: camera pitch range (deg, positive down).
PITCH_DEG = (0.0, 40.0)
#: fraction of the vertical half field of view the aim point may lie off the optical axis.
AIM_FRACTION = 0.75
#: ToF vertical half field of view (rad).
HALF_VFOV = math.atan((TOF_INTRINSICS.cy + 0.5) / TOF_INTRINSICS.fy)
YAW_JITTER_DEG = 5.0
KEEPOUT_M = 0.3
#: nearest camera-frame depth (m) a projected face is clipped at.
NEAR_M = 0.05
#: camera-frame depths (m) between which a cover group's faces count as measured. Nearer than
#: 0.5 m the SR4000 model saturates on a surface of IR reflectivity ρ ≥ 0.4 facing it (amplitude
#: 12000·ρ·cos(incidence)/range² above 20000: no range; a cane held over a table top sees a
#: saturated blank); its range wraps at 5 m (its unambiguous range at 30 MHz) and the amplitude
#: falls as 1/range², so beyond 4 m (a range of 4.0–4.5 m across the field of view) a corridor
#: wall seen at its far end's grazing angles is noise (low confidence, no normals, no plane).
#: The backdrop test counts every face at any depth (it bounds what the view shows, measured or not).
MEASURED_DEPTH_M = (0.5, 4.0)
#: largest angle (deg) between a cover group's face normal and the ray to it at which the face
#: counts as measured: the ToF's amplitude falls as cos(incidence) (below 1/6 of a frontal view's
#: beyond 80°) while a pixel's footprint on the surface stretches by 1/cos, so a table top a few
#: centimetres below a cane camera, or a corridor wall far ahead, returns range noise and no
#: plane. On a face's plane the points seen within this angle form a disk about the camera's foot
#: on the plane, of radius (camera's distance to the plane) × tan(angle).
MEASURED_INCIDENCE_DEG = 80.0


def distance_interval(drop: float, pitch: float, half: float) -> tuple[float, float]:
    """Horizontal distances D (m) at which a point ``drop`` m below the camera lies within
    ``half`` rad of the optical axis pitched ``pitch`` rad down: tan(pitch − half) ≤ drop / D ≤
    tan(pitch + half). Returns (lo, hi), lo ≥ hi when no distance works."""
    lo_a, hi_a = pitch - half, pitch + half
    t_lo, t_hi = math.tan(max(lo_a, -1.5)), math.tan(min(hi_a, 1.5))
    if abs(drop) < 1e-9:
        return (0.0, math.inf) if t_lo <= 0 <= t_hi else (1.0, 0.0)
    if drop > 0:
        if t_hi <= 0:
            return (1.0, 0.0)
        return drop / t_hi, (drop / t_lo if t_lo > 0 else math.inf)
    if t_lo >= 0:
        return (1.0, 0.0)
    return drop / t_lo, (drop / t_hi if t_hi < 0 else math.inf)


def draw_camera(site: Site, rng: np.random.Generator, max_tries: int = 2000) -> dict:
    """A camera for ``site`` (see the module docstring): {mount, height (m), pitch (rad, down),
    yaw (rad, from +x), position [x, y] (m, world), aim [x, y, z] (m, world)}."""
    x0, y0, x1, y1 = site.region
    keep = shapely.union_all([Polygon(p) for p in site.keepout]) if site.keepout else None
    mount, height, pitch = "", 0.0, 0.0
    for k in range(max_tries):
        if k % 10 == 0:
            mount = str(rng.choice(list(MOUNTS)))
            height = float(rng.uniform(*MOUNTS[mount]))
            pitch = math.radians(float(rng.uniform(*PITCH_DEG)))
        aim = site.aim(rng)
        lo, hi = distance_interval(height - float(aim[2]), pitch, AIM_FRACTION * HALF_VFOV)
        lo, hi = max(lo, site.distance[0]), min(hi, site.distance[1])
        if lo >= hi:
            continue
        dist = float(rng.uniform(lo, hi))
        bearing = math.radians(float(rng.uniform(-site.bearing_deg, site.bearing_deg)))
        xy = aim[:2] - dist * np.array([math.cos(bearing), math.sin(bearing)])
        if not (x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1):
            continue
        if keep is not None and keep.distance(Point(float(xy[0]), float(xy[1]))) < KEEPOUT_M:
            continue
        if not site.visible(np.array([xy[0], xy[1], height]), aim):
            continue
        yaw = bearing + math.radians(float(rng.uniform(-YAW_JITTER_DEG, YAW_JITTER_DEG)))
        T = camera_pose(height, pitch, yaw, float(xy[0]), float(xy[1]))
        if any(coverage(boxes, T, occluders=site.occluders, normal=face, measured=True) < need for boxes, need, face in site.cover_groups()):
            continue
        if any(coverage(boxes, T) > 1.0 - free for boxes, free in site.backdrop):
            continue
        return {"mount": mount, "height": height, "pitch": pitch, "yaw": yaw,
                "position": [float(xy[0]), float(xy[1])], "aim": [float(v) for v in aim]}
    raise RuntimeError(f"no camera pose found for the site in {max_tries} tries")


def camera_pose(height: float, pitch: float, yaw: float, x: float, y: float) -> np.ndarray:
    """T_world_camera (4×4) of a still camera (the sim's head model without head motion)."""
    return Head(height, pitch, 0.0).pose(x, y, yaw, 0.0, False)


def _clip_depth(pts: np.ndarray, bound: float, keep_far: bool) -> np.ndarray:
    """The convex polygon ``pts`` (N, 3) camera frame clipped to z ≥ ``bound`` (``keep_far``) or
    z ≤ ``bound`` (Sutherland–Hodgman)."""
    out = []
    for a, b in zip(pts, np.roll(pts, -1, axis=0)):
        ina, inb = (a[2] >= bound, b[2] >= bound) if keep_far else (a[2] <= bound, b[2] <= bound)
        if ina:
            out.append(a)
        if ina != inb:
            out.append(a + (b - a) * (bound - a[2]) / (b[2] - a[2]))
    return np.array(out).reshape(-1, 3)


def _within_incidence(corners: np.ndarray, n: np.ndarray, tu: np.ndarray, tv: np.ndarray, camera: np.ndarray,
                      max_incidence: float) -> np.ndarray | None:
    """The part (convex polygon (K, 3), world) of the rectangular face ``corners`` (4, 3) with
    outward unit normal ``n`` and in-plane unit axes ``tu``, ``tv`` that the camera at ``camera``
    sees within ``max_incidence`` rad of the normal (a disk about the camera's foot on the
    plane), or None."""
    d = float(n @ (camera - corners[0]))
    foot = camera - d * n - corners[0]
    disk = Point(float(foot @ tu), float(foot @ tv)).buffer(d * math.tan(max_incidence), quad_segs=8)
    rel = corners - corners[0]
    part = Polygon(np.stack([rel @ tu, rel @ tv], axis=1)).intersection(disk)
    if part.is_empty or part.area <= 0:
        return None
    uv = np.asarray(part.exterior.coords)[:-1]
    return corners[0] + uv[:, :1] * tu + uv[:, 1:] * tv


def _silhouettes(boxes: list[Box], world_from_camera: np.ndarray, intr: Intrinsics, normal: np.ndarray | None = None,
                 measured: bool = False) -> list[Polygon]:
    """Image polygons (px) of the faces of ``boxes`` that face the camera (only those whose
    outward normal is ``normal`` (world, unit) when given; with ``measured`` only their parts in
    :data:`MEASURED_DEPTH_M` seen within :data:`MEASURED_INCIDENCE_DEG` of their normal)."""
    R, t = world_from_camera[:3, :3], world_from_camera[:3, 3]
    polys = []
    for box in boxes:
        for n, tu, tv, corners in box.faces():
            if float(n @ (t - corners[0])) <= 1e-9 or (normal is not None and float(n @ normal) < 0.99):
                continue
            if measured:
                corners = _within_incidence(corners, n, tu, tv, t, math.radians(MEASURED_INCIDENCE_DEG))
                if corners is None:
                    continue
            cam = _clip_depth((corners - t) @ R, MEASURED_DEPTH_M[0] if measured else NEAR_M, True)
            if measured and len(cam) >= 3:
                cam = _clip_depth(cam, MEASURED_DEPTH_M[1], False)
            if len(cam) < 3:
                continue
            uv = np.stack([intr.fx * cam[:, 0] / cam[:, 2] + intr.cx, intr.fy * cam[:, 1] / cam[:, 2] + intr.cy], axis=1)
            poly = Polygon(uv)
            if poly.is_valid and poly.area > 0:
                polys.append(poly)
    return polys


def coverage(boxes: list[Box], world_from_camera: np.ndarray, intr: Intrinsics = TOF_INTRINSICS,
             occluders: list[Box] = (), normal: np.ndarray | None = None, measured: bool = False) -> float:
    """Fraction of the image covered by the faces of ``boxes`` that face the camera at
    ``world_from_camera`` (T_world_camera) — only their faces whose outward normal is ``normal``
    (world) when given, e.g. a table top's upper face, and with ``measured`` only their parts
    that the ToF measures (in :data:`MEASURED_DEPTH_M`, within :data:`MEASURED_INCIDENCE_DEG` of
    their normal) — less the silhouettes of ``occluders``
    (boxes that are nearer than ``boxes`` wherever they overlap in the image, e.g. a door leaf
    swung into the camera's room); occlusion by anything else is ignored."""
    polys = _silhouettes(boxes, world_from_camera, intr, normal, measured)
    if not polys:
        return 0.0
    image = shapely.box(-0.5, -0.5, intr.width - 0.5, intr.height - 0.5)
    seen = shapely.union_all(polys).intersection(image)
    hidden = _silhouettes(list(occluders), world_from_camera, intr)
    if hidden:
        seen = seen.difference(shapely.union_all(hidden))
    return float(seen.area / image.area)
