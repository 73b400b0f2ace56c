"""Scene plugin ``free-space``: obstacles and the free-space polygon (helmet paper §3.3, Fig. 2).

Per frame: the depth image is back-projected on a pixel grid (a point per ``stride`` × ``stride``
pixel cell: its centre pixel, or, when the centre has no depth but the cell was seen, the cell's
valid pixel nearest the centre; :func:`.kernels.grid_rays`); the
height of each point above the ``floor`` plane classifies it as floor,
obstacle (not floor and below the head + ``head_margin_m``) or out of reach; a point below the floor
(e.g. a stairway going down) is an obstacle, and so is the point where its viewing ray crossed the
floor plane (the floor is missing there: the edge of the drop), and so is the floor's edge where
the floor ends in the image: with a jump to something farther or below the floor (the line of
sight passes over a hidden drop: the first step of a stairway going down is hidden behind its
edge), or with nothing seen where the floor would be within the sensing range (a stairwell whose
steps are beyond the depth range; :func:`_drop_edges`); the obstacle points are
voxel-grid filtered (``voxel_m``, 0.10 m as in the paper) in the absolute frame
(``world_from_camera``) — the paper filters first, we classify first, because a 10 cm voxel that
straddles the floor and a shoe averages them into the floor; obstacles are grouped into vertical
Manhattan planes and Euclidean clusters (:mod:`.obstacles`); the axis-aligned bounding boxes of their floor projections
(of the group's points, not of its voxel centroids, grown by ``box_margin_m``; across a plane the
box spans its points' 2nd–98th percentiles, at least the plane's surface ± ``box_margin_m``, so
outlying noise does not thicken walls; a cluster the axis-aligned box fits badly, e.g. a box
turned on the floor, gets its minimum-area rectangle instead, :mod:`.boxes`) bound the free-space
polygon built by steps (a)–(d) (:mod:`.polygon`); with ``sensed_depth_m`` the polygon also ends
at the floor line at that depth (the depth camera's range; the floor beyond it is not measured,
so a drop there cannot be seen).

Choices where the paper is silent: the origin of the polygon is the camera's floor projection; the
field of view is the wedge between the directions of the image's left and right edges
(atan((cx + ½)/fx) to the left, atan((W − ½ − cx)/fx) to the right) about the camera's viewing
direction projected on the floor (pitch and roll ignored); a box that contains the origin (the user's own feet or
body) does not bound the polygon but is still reported as an obstacle; obstacles that are pieces
of a wall (a vertical plane at least ``wall_length_m`` long reaching ``wall_height_m`` above the
floor) bound the polygon but are not listed in ``obstacles`` (``manhattan-floor`` reports walls);
a vertical plane at least ``wall_length_m`` long whose end the camera does not see past (cut by the
image border or the depth range, or hidden) is assumed to continue there (``extend_walls``), so rays do not slip past the end of what the camera saw of it;
an obstacle whose top the image's bottom edge cuts is taken to reach the user (:func:`_near_side`:
the floor under the view between the user and the part in view is not known to be free;
:func:`_grown_to_user`).

With a ``pose`` (odometry), the boxes of obstacles seen in the last ``memory_s`` seconds still
bound the polygon until the frame sees them again or sees floor where they were (a low box or a
stair edge under the image's bottom edge as the user walks up to it; :mod:`.memory`, our
addition: the paper's polygon is per frame); a box grown under the view is remembered as a guess,
which gives way to a box of a later frame that meets it and whose near side is seen. A frame
whose ``tracking`` is lost clears them.

A ToF frame's pixels whose ``confidence`` is below ``min_confidence`` are invalid (default 0: the
sensor's own threshold decides; an SR4000's ranges beyond its 5 m ambiguity range come back near,
with a low confidence, and would otherwise be an obstacle at the user's feet).

Speed: the loops run compiled (:mod:`.kernels`, numba with ``nogil``, so the other pipeline stages
run meanwhile); NumPy is left for the few large whole-array steps.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import Field

from navaid import FreeSpace, Intrinsics, Obstacle, PluginConfig, Scene, State, hookimpl

from .kernels import drop_edge_mask, grid_rays, group_extents, group_means, load_kernels, percentile75_exceeds, valid_mask_u8
from .memory import BlindZoneMemory
from .obstacles import classify_heights, group_obstacles, voxel_downsample
from .boxes import box_corners, contains, distance, floor_box
from .polygon import free_space_polygon

__all__ = ["FreeSpacePlugin"]

_SEEN_FRACTION = 0.2  # a pixel cell with at least this fraction of valid pixels was seen


class FreeSpaceConfig(PluginConfig):
    stride: int = Field(6, ge=1, le=16, description="back-project one point per stride × stride pixel cell (px at a 640-px-wide image, scaled with the width: 176-px ToF → 2; 1–16)")
    voxel_m: float = Field(0.10, gt=0.01, le=0.5, description="voxel-grid filter edge (m, 0.01–0.5)")
    min_confidence: float = Field(0.0, ge=0.0, le=1.0, description="ToF frames: a pixel whose confidence (0–1) is below this is invalid (0–1; 0 keeps every pixel, as the sensor's own threshold is usually the place: an SR4000's phase-wrapped far ranges come back near with a low confidence, 0.3 drops them in the sim's ToF mode)")
    max_depth_m: float = Field(8.0, gt=0.5, le=20.0, description="ignore depth beyond this (m, 0.5–20)")
    floor_tol_m: float = Field(0.05, gt=0.0, le=0.3, description="a point within this height of the floor is floor (m at zero depth, 0–0.3)")
    floor_tol_z2: float = Field(0.003, ge=0.0, le=0.05, description="growth of the floor tolerance with depth² (m/m², 0–0.05)")
    head_margin_m: float = Field(0.3, ge=0.0, le=2.0, description="points higher than the camera (head) + this are out of reach, not obstacles (m, 0–2; the paper's 0.5 m would make a 2.05 m door lintel close the doorway for a 1.65 m camera)")
    box_margin_m: float = Field(0.01, ge=0.0, le=0.5, description="grow every obstacle box by this on each side (m, 0–0.5; the box of a group's points already reaches past the surface by their noise; 0.03 m closed the 0.2–0.3 m gaps between boxes seen from 2–4 m, the guidance keeps its own clearance)")
    max_range_m: float = Field(10.0, gt=0.5, le=50.0, description="rays that meet no box end at this range (m, 0.5–50)")
    sensed_depth_m: float | None = Field(None, gt=0.5, le=20.0, description="the depth sensor's range along its optical axis (m, 0.5–20): the polygon also ends where the floor lies deeper than this (a structured-light camera's floor stops at a line across the view, not at a circle); none: rays end at max_range_m only, as the paper")
    arc_step_deg: float = Field(2.0, gt=0.1, le=15.0, description="vertex spacing along the maximum-range arc (deg, 0.1–15)")
    min_cluster_voxels: int = Field(3, ge=1, description="smallest Euclidean cluster kept as an obstacle (voxels, ≥ 1)")
    wall_length_m: float = Field(1.0, gt=0.0, description="a vertical plane at least this long (m, > 0) reaching wall_height_m is a wall: it bounds the polygon but is not listed as an obstacle")
    extend_walls: bool = Field(True, description="a vertical plane at least wall_length_m long that the view cut (the camera does not see past its end) continues: its box is extended by max_range_m there")
    wall_height_m: float = Field(1.5, gt=0.0, description="height above the floor (m, > 0) the top of a vertical plane must reach to be a wall")
    memory_s: float = Field(3.0, ge=0.0, le=30.0, description="with a `pose`: the boxes of obstacles seen within this many seconds still bound the polygon until seen again or seen to be floor (the camera's blind zone under the image's bottom edge; s, 0–30; 0 = per frame only, as the paper)")


def _depth_map(frame, min_confidence: float) -> np.ndarray:
    """Depth along the optical axis (H, W, m; 0 = invalid) of the frame: ``depth``, or the z of
    ``points``; a ToF pixel whose ``confidence`` is below ``min_confidence`` is invalid."""
    depth = frame.depth if frame.depth is not None else np.asarray(frame.points)[..., 2]
    if frame.confidence is not None and min_confidence > 0:
        depth = np.where(np.asarray(frame.confidence) >= min_confidence, depth, 0.0)
    return np.ascontiguousarray(depth)  # once: a ToF frame's z is a strided view of its points


def _grid_points(state: State, depth: np.ndarray, stride: int, max_depth: float, cell_valid: np.ndarray,
                 seen_fraction: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera-frame points (h, w, 3) of the frame, one per stride × stride pixel cell (m; the
    cell's centre pixel, or its valid pixel nearest the centre when the centre is invalid and
    ``seen_fraction`` of the cell is valid (``cell_valid``, :func:`_cell_valid_fraction`):
    :func:`.kernels.grid_rays`), their validity (h, w;
    from the ``depth`` map of :func:`_depth_map`) and the viewing ray (h, w, 3; z = 1) of every
    grid point, valid or not."""
    frame = state.frame
    k = frame.intrinsics
    z, valid, rays, rows, cols = grid_rays(depth, stride, float(k.fx), float(k.fy), float(k.cx),
                                           float(k.cy), float(max_depth), cell_valid, float(seen_fraction))
    pts = np.asarray(frame.points, dtype=np.float64)[rows, cols] if frame.points is not None else rays * z[..., None]
    return pts, valid, rays


def _cell_valid_fraction(depth: np.ndarray, stride: int, shape: tuple[int, int], max_depth: float) -> np.ndarray:
    """(h, w): the fraction of valid depth pixels in the stride × stride pixel cell of each grid
    point (the cell of :func:`.kernels.grid_rays`). A random dropout of the grid pixel, frequent near the
    range limit, leaves its cell mostly valid; a speckle seen through an opening leaves it empty."""
    h, w = shape
    lo, hi = depth.dtype.type(0.05), depth.dtype.type(max_depth)  # compared in the depth's dtype
    ok = valid_mask_u8(depth, lo, hi, h * stride, w * stride)
    # area interpolation by an integer factor is the block mean (of 0/255, rounded to 1/255)
    return cv2.resize(ok, (w, h), interpolation=cv2.INTER_AREA) / 255.0


def _drop_edges(
    grid: np.ndarray, valid: np.ndarray, cell_valid: np.ndarray, rays: np.ndarray, plane: np.ndarray, tol: float,
    tol_z2: float, z_limit: float, range_margin: float = 0.1, seen_fraction: float = _SEEN_FRACTION,
    bridge_m: float = 0.5, step_m: float = 0.05,
) -> np.ndarray:
    """Points (m, 3) on the floor where the floor ends in the image (the edge of a drop).

    Along each image column, upwards (farther on the floor), the last point of a run of ground
    (within twice the floor tolerance: the far floor is noisy) is an edge when the next valid
    point above it (across any run of missing depth) is not ground and lies below the floor plane
    or farther by a jump (0.25 m + 0.02·z²): the line of sight passes over the edge into a hidden
    region (e.g. the first step of a stairway going down hidden behind its edge); or when no pixel
    cell above its upper neighbour's is seen (has ``seen_fraction`` of its pixels valid) although
    the ray of the grid point above would meet the floor plane nearer than the sensing limit
    ``z_limit`` − ``range_margin`` (m), or nearer than ``z_limit`` itself when its pixel cell has
    no valid pixel at all: the floor was in range there and was not seen (the stairwell beyond
    the edge is out of range). Floor near the limit loses pixels to noise, hence the margin, but
    it keeps some in every cell: in the sim's Kinect model, on open floor, 0.73–0.35 of a cell's
    pixels on average where its ray meets the floor 4.40–4.55 m deep, and no empty cell nearer
    than 4.55 m. Missing depth followed by ground again is a hole in the floor, not an edge;
    floor that leaves the sensing range is not an edge either; a valid grid point without a valid
    neighbour above or below it in its column is speckle and is not the next point above.

    The edge is a line across the image but its points, one per column, lie up to a grid row
    apart on the floor (~0.15 m at 4 m): points of neighbouring columns (≤ 2 apart) closer than
    ``bridge_m`` are joined by points every ``step_m`` (m), so the edge is one obstacle without
    gaps for the rays to slip through."""
    n, d = plane[:3], plane[3]
    grid = np.ascontiguousarray(grid)
    edge = drop_edge_mask(grid, grid @ n + d, valid, np.ascontiguousarray(cell_valid), rays @ n, float(d), float(tol),
                          float(tol_z2), float(z_limit), float(range_margin), float(seen_fraction))
    _, c = np.nonzero(edge)
    # the edge points, dropped onto the floor plane along n
    pts = grid[1:][edge]
    pts = pts - (pts @ n + d)[:, None] * n
    return _bridge(pts, c, bridge_m, step_m)


def _bridge(points: np.ndarray, cols: np.ndarray, max_gap: float, step: float) -> np.ndarray:
    """``points`` (m, 3) plus points every ``step`` (m) on the segments joining two of them whose
    grid columns ``cols`` differ by 1 or 2 and which are closer than ``max_gap`` (m)."""
    if len(points) < 2:
        return points
    order = np.argsort(cols, kind="stable")
    points, cols = points[order], cols[order]
    # candidate pairs (i, j): j among the points of columns cols[i] + 1 … cols[i] + 2
    lo = np.searchsorted(cols, cols + 1, side="left")
    count = np.searchsorted(cols, cols + 2, side="right") - lo
    i = np.repeat(np.arange(len(cols)), count)
    j = lo[i] + np.arange(len(i)) - np.repeat(np.cumsum(count) - count, count)
    dist = np.linalg.norm(points[j] - points[i], axis=1)
    close = dist < max_gap
    i, j, dist = i[close], j[close], dist[close]
    if len(i) == 0:
        return points
    k = np.maximum(np.ceil(dist / step).astype(int), 1)
    pair = np.repeat(np.arange(len(i)), k)
    t = (np.arange(len(pair)) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    fill = points[i[pair]] + t[:, None] * (points[j[pair]] - points[i[pair]])
    return np.concatenate([points, fill])


def _percentiles(x: np.ndarray, q: list[float], median: bool = False) -> list[float]:
    """The linear percentiles ``q`` (%) of the values ``x`` (n ≥ 1), and their median after them
    when ``median``, as ``np.percentile`` and ``np.median`` give them, from one partition."""
    n = len(x)
    fractions = np.true_divide(q, 100)
    at = (n - 1) * fractions  # NumPy's virtual indices of the linear method
    below = np.minimum(np.floor(at).astype(int), n - 1)
    above = np.where(at >= n - 1, n - 1, below + 1)
    mid = [(n - 1) // 2, n // 2]
    s = np.partition(x, np.unique(np.concatenate([mid, below, above])))
    out = []
    for i, t in enumerate(at - np.floor(at)):
        a, b = float(s[below[i]]), float(s[above[i]])
        t = 0.0 if at[i] >= n - 1 else float(t)
        out.append(b - (b - a) * (1.0 - t) if t >= 0.5 else a + (b - a) * t)  # NumPy's _lerp
    if median:
        out.append(float(s[mid[0]]) if n % 2 else float((s[mid[0]] + s[mid[1]]) / 2.0))
    return out


_MEMORY_MARGIN_M = 1.0  # remembered boxes reach this far beyond the blind zone (m)


def _blind_zone_m(k: Intrinsics, plane_cam: np.ndarray, foot_cam: np.ndarray, max_range_m: float) -> float:
    """Distance (m) from the camera's floor point ``foot_cam`` to where the ray of the image's
    bottom-centre pixel meets the floor (``plane_cam`` [n, d], camera frame): the near floor the
    camera does not see; ``max_range_m`` when that ray misses the floor."""
    ray = np.array([0.0, (k.height - 1 - k.cy) / k.fy, 1.0])
    denom = float(plane_cam[:3] @ ray)
    if denom >= -1e-9:
        return max_range_m
    hit = ray * (-plane_cam[3] / denom)
    return float(min(np.linalg.norm(hit - foot_cam), max_range_m))


def _depth_limit_segment(plane_cam: np.ndarray, T_abs_cam: np.ndarray, depth_m: float) -> np.ndarray | None:
    """(2, 2) absolute-frame (x, y) ends of the floor line at ``depth_m`` (m) along the optical
    axis: where the floor plane ``plane_cam`` (n·X + d = 0, camera frame) meets the plane z =
    ``depth_m``; ±3 ``depth_m`` either side of the point nearest the camera, so it spans the view.
    None when the floor is parallel to the image plane (no such line)."""
    n, d = plane_cam[:3], float(plane_cam[3])
    u = np.cross(n, [0.0, 0.0, 1.0])  # the line's direction
    if np.linalg.norm(u) < 1e-6:
        return None
    u /= np.linalg.norm(u)
    # the line's point nearest the camera: n·p = −d, z = depth_m, u·p = 0
    p0 = np.linalg.solve(np.array([n, [0.0, 0.0, 1.0], u]), [-d, depth_m, 0.0])
    ends_cam = np.array([p0 - 3.0 * depth_m * u, p0 + 3.0 * depth_m * u])
    return (ends_cam @ T_abs_cam[:3, :3].T + T_abs_cam[:3, 3])[:, :2]


def camera_heading(R_abs_cam: np.ndarray) -> float:
    """Horizontal viewing direction (rad, absolute frame) of the camera: its optical axis projected
    on the floor, or its image-up direction (−y) when it looks straight down."""
    for axis in (R_abs_cam[:, 2], -R_abs_cam[:, 1]):
        if np.hypot(axis[0], axis[1]) > 0.2:
            return float(np.arctan2(axis[1], axis[0]))
    return float(np.arctan2(R_abs_cam[1, 2], R_abs_cam[0, 2]))


#: how far ahead of the camera's floor point a box grown under the view stops (m): the user's own
#: body and feet, which a box must not contain (it would then no longer bound the polygon)
_BODY_M = 0.3


def _heading_axis(forward_abs: np.ndarray) -> tuple[int, float]:
    """The absolute floor axis (0: x, 1: y) nearest the camera's optical axis ``forward_abs``
    and the sign (±1) of the heading along it."""
    a = int(np.argmax(np.abs(forward_abs[:2])))
    return a, (1.0 if forward_abs[a] > 0 else -1.0)


def _near_side(lo: np.ndarray, hi: np.ndarray, top: float, view: "_View") -> str:
    """What the view shows of the near side of the box [``lo``, ``hi``] (absolute x, y, m) of an
    obstacle ``top`` m high: "hidden" (its top may go on under the image's bottom edge), "seen"
    (the camera sees that the box ends there) or "unknown" (beside the image).

    The near side is the box's side facing the camera along the absolute axis nearest the
    camera's heading. Points 0.1 m nearer than it, just under the top (2 cm), at the box's two
    lateral ends and middle, are projected into the image: "hidden" when one falls below the
    bottom row (inside the image's width), "seen" when all three are in the image."""
    a, sign = _heading_axis(view.forward_abs)
    near = lo[a] if sign > 0 else hi[a]
    where = []
    for across in (lo[1 - a], 0.5 * (lo[1 - a] + hi[1 - a]), hi[1 - a]):
        p = np.zeros(3)
        p[a], p[1 - a] = near - sign * 0.1, across
        p[2] = view.floor_z(p[0], p[1]) + top - 0.02
        where.append(view.where(p))
    if "below" in where:
        return "hidden"
    return "seen" if all(w == "in" for w in where) else "unknown"


def _grown_to_user(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, forward_abs: np.ndarray,
                   known: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The box [``lo``, ``hi``] (absolute x, y, m) of an obstacle whose near side is hidden under
    the image's bottom edge (:func:`_near_side`), taken to reach towards the user: its near side
    moves to ``_BODY_M`` ahead of ``origin`` (the camera's floor point), or only to the nearest
    of the ``known`` boxes ((K, 4, 2): the frame's other obstacles, the remembered ones) in its
    way across the same lateral span (their far side; the near side of one that overlaps the
    box: what was seen of the obstacle from farther off); None when that is within 5 cm of the
    near side. Corridor seed 79: a 0.41 m box beside the start, of which only the far 3 cm of its
    top come into view at the image's bottom corner, counted 1.2 % of the polygon unsafe.
    Stairs-up seed 3 at the foot of its stairs: a tread seen at the bottom edge would, without
    the known boxes, reach over the lower steps and the floor before them, seen from afar, to the
    user. Our addition: the paper's polygon takes the floor between the user and the first seen
    vertex as free."""
    a, sign = _heading_axis(forward_abs)
    near_ahead = sign * ((lo[a] if sign > 0 else hi[a]) - origin[a])  # distance ahead of the origin
    ahead = np.sort(sign * (known[:, :, a] - origin[a]), axis=1)[:, [0, -1]]  # (K, 2) nearest, farthest
    across = np.sort(known[:, :, 1 - a], axis=1)[:, [0, -1]]
    in_way = (across[:, 0] < hi[1 - a]) & (across[:, 1] > lo[1 - a]) & (ahead[:, 0] < near_ahead)
    stop = max([_BODY_M, *np.where(ahead[:, 1] < near_ahead, ahead[:, 1], ahead[:, 0])[in_way]])
    if near_ahead - stop <= 0.05:  # within half a voxel: nothing to grow
        return None
    lo, hi = lo.copy(), hi.copy()
    (lo if sign > 0 else hi)[a] = origin[a] + sign * stop
    return lo, hi


class _View:
    """What the camera saw: answers whether a point (absolute frame) is seen through."""

    def __init__(self, state: State, depth: np.ndarray, T_abs_cam: np.ndarray, plane_cam: np.ndarray, z_limit: float):
        self.depth = depth
        self.k = state.frame.intrinsics
        self.T_cam_abs = np.linalg.inv(T_abs_cam)
        self.camera_abs = T_abs_cam[:3, 3]  # the camera centre (absolute frame, m)
        self.forward_abs = T_abs_cam[:3, 2]  # the optical axis (absolute frame)
        self.plane_abs = self.T_cam_abs.T @ plane_cam
        self.z_limit = z_limit

    def floor_z(self, x: float, y: float) -> float:
        a, b, c, d = self.plane_abs
        return float(-(a * x + b * y + d) / c)

    def _project(self, p_abs: np.ndarray) -> tuple[float, float, float] | None:
        """(u, v, z) of ``p_abs`` (pixel coordinates, depth m), or None when it is not in front of
        the camera (z ≤ 0.05 m)."""
        q = self.T_cam_abs[:3, :3] @ p_abs + self.T_cam_abs[:3, 3]
        if q[2] <= 0.05:
            return None
        return self.k.fx * q[0] / q[2] + self.k.cx, self.k.fy * q[1] / q[2] + self.k.cy, float(q[2])

    def _pixel(self, p_abs: np.ndarray, margin_m: float = 0.25) -> tuple[int, int, float] | None:
        """(u, v, z) of ``p_abs`` in the image, when it projects inside it nearer than the
        sensing limit less ``margin_m``, else None."""
        uvz = self._project(p_abs)
        if uvz is None or uvz[2] >= self.z_limit - margin_m:
            return None
        u, v = int(round(uvz[0])), int(round(uvz[1]))
        h, w = self.depth.shape[:2]
        return (u, v, uvz[2]) if 0 <= u < w and 0 <= v < h else None

    def where(self, p_abs: np.ndarray) -> str:
        """Where ``p_abs`` projects: "in" the image, "below" its bottom row (within its width),
        or "out" (behind the camera, beside or above the image)."""
        uvz = self._project(p_abs)
        if uvz is None or not -0.5 <= uvz[0] <= self.k.width - 0.5 or uvz[1] < -0.5:
            return "out"
        return "below" if uvz[1] > self.k.height - 0.5 else "in"

    def _patch(self, u: int, v: int, window: int) -> np.ndarray:
        return self.depth[max(v - window, 0):v + window + 1, max(u - window, 0):u + window + 1]

    def sees_beyond(self, p_abs: np.ndarray, margin: float = 0.1, window: int = 6) -> bool:
        """Whether the camera sees past ``p_abs``: it projects inside the image, nearer than the
        sensing limit, and the depth measured around its pixel (75th percentile of the valid
        depths within ± ``window`` px; structured-light shadows leave holes beside edges) is
        beyond it by ``margin`` (m)."""
        px = self._pixel(p_abs)
        return px is not None and bool(percentile75_exceeds(self.depth, px[0], px[1], window, px[2] + margin))

    def sees_nothing(self, p_abs: np.ndarray, window: int = 6, empty_fraction: float = 0.02) -> bool:
        """Whether a surface at ``p_abs`` would have been measured (inside the image, nearer than
        the sensing limit) and there is no depth around its pixel (at most ``empty_fraction`` of
        the ± ``window`` px window valid): the view passes it and meets nothing in range."""
        px = self._pixel(p_abs)
        if px is None:
            return False
        patch = self._patch(px[0], px[1], window)
        return np.count_nonzero(patch > 0) <= empty_fraction * patch.size

    def sees_floor(self, p_abs: np.ndarray, window: int = 3, tolerance_m: float = 0.15) -> bool:
        """Whether the floor point ``p_abs`` is measured: nearer than the sensing limit less
        0.05 m, a third of the ± ``window`` px window around its pixel valid (floor near the limit
        loses pixels to noise), and their median depth within ``tolerance_m`` of the point's."""
        px = self._pixel(p_abs, margin_m=0.05)
        if px is None:
            return False
        patch = self._patch(px[0], px[1], window)
        valid = patch[patch > 0]
        return len(valid) >= patch.size / 3 and abs(float(np.median(valid)) - px[2]) <= tolerance_m


class FreeSpacePlugin(Scene):
    """Obstacles and the walkable free-space polygon of each frame (see the module docstring)."""

    name = "free-space"
    Config = FreeSpaceConfig
    needs = ("depth", "floor", "world_from_camera")
    uses = ("pose", "tracking")
    provides = ("free_space", "obstacles")

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        self._memory = BlindZoneMemory(self.config.memory_s, tolerance_m=self.config.voxel_m)

    def open(self) -> None:
        load_kernels()

    def process(self, state: State):
        c = self.config
        if state.world_from_camera is None or state.floor is None:
            return None  # no orientation or floor this frame: no polygon rather than a wrong one
        T = np.asarray(state.world_from_camera, dtype=np.float64)
        R, t = T[:3, :3], T[:3, 3]
        plane = np.asarray(state.floor.plane_camera, dtype=np.float64)
        plane = plane / np.linalg.norm(plane[:3])
        stride = max(1, round(c.stride * state.frame.intrinsics.width / 640))
        depth = _depth_map(state.frame, c.min_confidence)
        shape = (-(-depth.shape[0] // stride), -(-depth.shape[1] // stride))  # the grid's (h, w)
        cells = _cell_valid_fraction(depth, stride, shape, c.max_depth_m)
        grid, valid, rays = _grid_points(state, depth, stride, c.max_depth_m, cells, _SEEN_FRACTION)
        pts = grid[valid]
        if len(pts) == 0:
            return None
        # heights classify the points before the voxel filter (a 10 cm voxel straddling the floor
        # and a shoe would average them into the floor)
        h_raw = pts @ plane[:3] + plane[3]
        head = float(plane[3])  # the camera's height above the floor
        on_floor, obstacle = classify_heights(h_raw, pts[:, 2], head + c.head_margin_m, c.floor_tol_m, c.floor_tol_z2)
        # a point below the floor was seen through a hole: where its ray crossed the floor plane
        # the floor is missing (the edge of a drop, e.g. a stairway going down); so is it past a
        # floor edge behind which the view jumps farther
        below = obstacle & (h_raw < 0)
        # the sensing limit as far as this frame shows it (edges; the view's test keeps a margin)
        z_view, z_limit = _percentiles(pts[:, 2], [99.5, 99.9])
        edges = _drop_edges(grid, valid, cells, rays, plane, c.floor_tol_m, c.floor_tol_z2, float(z_limit))
        obs_pts = np.concatenate([pts[obstacle], pts[below] * (plane[3] / (plane[3] - h_raw[below]))[:, None], edges])
        obs_pts_h = np.concatenate([h_raw[obstacle], h_raw[below], np.zeros(len(edges))])
        # the heights of the points in the grid's last two rows (at the image's bottom edge; drop
        # edges: none), -inf elsewhere
        rows = np.broadcast_to(np.arange(valid.shape[0])[:, None], valid.shape)[valid]
        at_bottom = np.concatenate([rows[obstacle], rows[below], np.full(len(edges), -1)]) >= valid.shape[0] - 2
        h_at_bottom = np.where(at_bottom, obs_pts_h, -np.inf)
        # voxel grid in the absolute frame (the paper filters, then transforms; the grid is aligned
        # with the Manhattan axes so wall planes fall into voxel layers)
        pts_abs = obs_pts @ R.T + t
        obs_abs, voxel_of = voxel_downsample(pts_abs, c.voxel_m)
        obs_cam = (obs_abs - t) @ R
        obs_h = np.bincount(voxel_of, weights=obs_pts_h, minlength=len(obs_abs)) / np.maximum(
            np.bincount(voxel_of, minlength=len(obs_abs)), 1
        )
        group_of_voxel, plane_axis = group_obstacles(obs_abs, c.voxel_m, min_cluster_points=c.min_cluster_voxels)
        view = _View(state, depth, T, plane, float(z_view))
        origin_cam = -plane[3] * plane[:3]  # camera centre projected on the floor
        origin = (R @ origin_cam + t)[:2]
        k = state.frame.intrinsics
        tracking = state.tracking is None or state.tracking.ok  # a lost odometry's pose may jump
        remembering = c.memory_s > 0 and state.pose is not None and tracking  # the absolute frame is fixed to the world
        boxes, obstacles, seen, guessed, whole = [], [], [], [], []
        if len(plane_axis):
            known = self._memory.seen_boxes() if remembering else np.zeros((0, 4, 2))
            boxes, obstacles, seen, guessed, whole = self._boxes(plane_axis, group_of_voxel, voxel_of, pts_abs, obs_abs, obs_cam,
                                                                 obs_h, h_at_bottom, origin, view, known)
        if remembering:
            reach = _blind_zone_m(k, plane, origin_cam, c.max_range_m) + _MEMORY_MARGIN_M
            # the floor points only matter to boxes remembered from earlier frames
            floor_xy = pts[on_floor, :] @ R[:2].T + t[:2] if len(self._memory) else np.zeros((0, 2))
            remembered = self._memory.update(state.timestamp, seen, floor_xy, origin, reach, guessed, whole)
            boxes = boxes + remembered
        else:
            self._memory.clear()
        # the image's left and right edges (pixel borders) seen from the optical axis
        left, right = np.arctan((k.cx + 0.5) / k.fx), np.arctan((k.width - 0.5 - k.cx) / k.fx)
        heading = camera_heading(R) + (left - right) / 2.0
        limit = None if c.sensed_depth_m is None else _depth_limit_segment(plane, T, c.sensed_depth_m)
        poly = free_space_polygon(origin, heading, (left + right) / 2.0, boxes, c.max_range_m, np.deg2rad(c.arc_step_deg), limit)
        poly_cam = self._on_floor_camera(poly, plane, T)
        obstacles.sort(key=lambda o: o.distance)
        return {"free_space": FreeSpace(polygon_abs=poly, polygon_camera=poly_cam), "obstacles": obstacles}

    def _boxes(self, plane_axis, group_of_voxel, voxel_of, pts_abs, obs_abs, obs_cam, obs_h, h_at_bottom, origin, view, known):
        """The floor boxes (4, 2 corners, absolute frame) that bound the polygon, the obstacles
        (walls left out) of the groups of :func:`.obstacles.group_obstacles`, and for the
        blind-zone memory their floor boxes, whether each was grown under the view (a guess) and
        whether its near side is seen (:func:`_near_side`, :func:`_grown_to_user`); see the module
        docstring. ``h_at_bottom``: the obstacle points' heights above the floor (m) in the grid's
        last two rows, -inf elsewhere; ``known`` (K, 4, 2): the remembered boxes that are not
        guesses. The per-group extremes, heights and centroids are compiled reductions
        (:mod:`.kernels`)."""
        c = self.config
        n = len(plane_axis)
        # the boxes come from the points themselves, not the voxel centroids: group of each point
        group_of_point = group_of_voxel[voxel_of]
        xy_min, xy_max = group_extents(np.ascontiguousarray(pts_abs[:, :2]), group_of_point, n)
        order = np.argsort(group_of_point, kind="stable")  # the points of each group, by sorting once
        ends = np.searchsorted(group_of_point[order], np.arange(n + 1))

        def xy_of(gi: int) -> np.ndarray:
            return pts_abs[order[ends[gi]:ends[gi + 1]], :2]

        lo, hi = xy_min - c.box_margin_m, xy_max + c.box_margin_m
        h_min, h_max = group_extents(obs_h[:, None], group_of_voxel, n)
        top = np.where(h_max[:, 0] > 0, h_max[:, 0], h_min[:, 0])
        centroids = group_means(np.hstack([obs_abs, obs_cam]), group_of_voxel, n)
        centroid_abs, centroid_cam = centroids[:, :3], centroids[:, 3:]
        is_wall = np.zeros(n, bool)
        for gi in np.flatnonzero(plane_axis >= 0):
            # a plane's box across it: its surface (median) ± the margin, not the noise's spread
            a = int(plane_axis[gi])
            xy = xy_of(gi)
            p2, p98, surface = _percentiles(xy[:, a], [2.0, 98.0], median=True)
            lo[gi, a] = min(surface - c.box_margin_m, p2)
            hi[gi, a] = max(surface + c.box_margin_m, p98)
            length = xy_max[gi, 1 - a] - xy_min[gi, 1 - a]
            if c.extend_walls and length >= c.wall_length_m:
                self._extend_cut_ends(lo[gi], hi[gi], 1 - a, a, surface, xy[:, 1 - a], view)
            is_wall[gi] = length >= c.wall_length_m and top[gi] >= c.wall_height_m
        # a cluster's box may be turned (.boxes.floor_box); a plane's is the Manhattan frame's
        corners = [box_corners(lo[gi], hi[gi]) if plane_axis[gi] >= 0 else floor_box(xy_of(gi), lo[gi], hi[gi], c.box_margin_m)
                   for gi in range(n)]
        # a box that contains the origin (the user's feet or body) does not bound the polygon
        stacked = np.stack(corners) if corners else np.zeros((0, 4, 2))
        contains_origin = contains(stacked, origin)
        # an obstacle's top that the image's bottom edge cuts may go on under it, towards the user:
        # the group's top seen in the bottom rows (within 5 cm; not a drop's edge or a side face)
        cut = group_extents(h_at_bottom[:, None], group_of_point, n)[1][:, 0] >= top - 0.05
        bounds, guessed, whole = list(corners), np.zeros(n, bool), np.zeros(n, bool)
        for gi in np.flatnonzero(~is_wall & (top > c.floor_tol_m) & ~contains_origin):
            near_side = _near_side(lo[gi], hi[gi], float(top[gi]), view)
            whole[gi] = near_side == "seen"
            if near_side == "hidden" and cut[gi]:
                others = np.concatenate([stacked[np.arange(n) != gi], known])
                under = _grown_to_user(lo[gi], hi[gi], origin, view.forward_abs, others)
                if under is not None:
                    bounds[gi], guessed[gi] = box_corners(*under), True
        boxes = [bounds[gi] for gi in np.flatnonzero(~contains_origin)]
        gap = distance(stacked, origin)
        rel = centroid_abs[:, :2] - origin
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        obstacles = [
            Obstacle(centroid_camera=centroid_cam[gi], footprint_abs=corners[gi], height=float(top[gi]),
                     distance=float(gap[gi]), bearing=float(bearing[gi]))
            for gi in np.flatnonzero(~is_wall)
        ]
        seen = [bounds[gi] for gi in np.flatnonzero(~is_wall)]
        return boxes, obstacles, seen, list(guessed[~is_wall]), list(whole[~is_wall])

    def _extend_cut_ends(self, lo, hi, axis: int, wall_axis: int, surface: float, along: np.ndarray,
                         view: "_View") -> None:
        """Extend (in place) the box [lo, hi] of a vertical plane (``surface`` on absolute axis
        ``wall_axis``, running along ``axis``) by ``max_range_m`` at each end where the view cut it.

        Test points 0.15 m and 0.35 m beyond the end, on the plane at 0.3 m and 0.8 m above the
        floor, are projected into the image: when the camera sees past one of them (the depth
        measured around it lies beyond it, e.g. through a doorway), the plane really ends; so it
        does when there is no depth around one although the plane would have been measured there
        and the floor is seen passing under the gap (0.2 m past the plane's surface, beyond a
        wall's thickness: a doorway 4 m away whose far room is out of range; not the edge of a
        stairwell going down, whose floor ends at the plane: there the view meets a lower
        tread); otherwise (outside the image, beyond the range, or something in front) the
        plane is assumed to continue."""
        away = 1.0 if surface >= view.camera_abs[wall_axis] else -1.0

        def point(along_m: float, across_m: float, height_m: float) -> np.ndarray:
            p = np.zeros(3)
            p[axis], p[wall_axis] = along_m, across_m
            p[2] = view.floor_z(p[0], p[1]) + height_m
            return p

        def sees_past(at: float) -> bool:  # at: a position along the plane beyond its end
            tests = [point(at, surface, height) for height in (0.3, 0.8)]
            return (any(view.sees_beyond(p) for p in tests)
                    or (any(view.sees_nothing(p) for p in tests) and view.sees_floor(point(at, surface + away * 0.2, 0.0))))

        for end, sign, bound in ((along.min(), -1.0, lo), (along.max(), 1.0, hi)):
            if not any(sees_past(end + sign * offset) for offset in (0.15, 0.35)):
                bound[axis] += sign * self.config.max_range_m

    @staticmethod
    def _on_floor_camera(poly_abs: np.ndarray, plane_cam: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) on the floor plane below the absolute (x, y) vertices."""
        plane_abs = np.linalg.inv(T).T @ plane_cam
        a, b, cz, d = plane_abs
        z = -(a * poly_abs[:, 0] + b * poly_abs[:, 1] + d) / cz
        X = np.column_stack([poly_abs, z])
        return (X - T[:3, 3]) @ T[:3, :3]


@hookimpl
def navaid_register_plugins(register):
    register(FreeSpacePlugin)
