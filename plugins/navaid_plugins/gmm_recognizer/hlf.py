"""High Level Features (HLF, Fig. 6 of Ye et al. 2016), the HLF vectors and Q_1 … Q_6.

An HLF is a set of inter-plane relationships (read from the LLF matrices) that exists in one
object model; a patch that has one is a *complex plane* and gets the HLF vector: its BF vector
[O, A, H] extended by the HLF's parameters. A ground or wall plane (an *elementary plane*) keeps
[O, A, H]. Q_t (N×N) records which patches P_j take part in patch P_i's HLF-t.

HLF-1, co-planar with distance d (doorway): A and B vertical and coplanar, not adjacent,
    d = plane-distance (the opening's width). A wall whose opening is bridged by a lintel is one
    patch; its coplanar parts in ``DOOR_BAND_M`` above the ground (in its lowest ``LOW_BAND_M``
    when the ground height is assumed, not measured) are split at the widest gap between them
    (d = the gap) and the patch is its own partner (Q_1[i, i]).
HLF-2, parallel and face-to-face with distance d (hallway): A and B vertical, parallel, not
    coplanar, their normals (towards the viewer) opposite, overlapping along the corridor,
    d = parallel-distance (the hallway's width) to the largest such B (the corridor's other side
    wall; a small parallel fragment nearer to A, e.g. a strip of mixed pixels, is not it).
HLF-3, step-shape with distance d (stairway): A and C parallel, of the same orientation, near
    each other (plane-distance below ``STEP_NEAR_M``: joined by the riser or tread B between
    them) and offset by one step: horizontal A, C differ in height by d (the riser); vertical
    A, C face the same way, are d apart (the tread) and a horizontal B (the tread) is adjacent to
    both; A does not hang over a horizontal patch (see HLF-4: a monitor's screen over its desk,
    whose front face below makes a step-shape with it). Our
    addition for a flight seen from afar or from above (at 176×144 a tread is a few
    pixels deep and the treads and risers blur into one slanted patch): a patch of at least
    ``FLIGHT_AREA_M2`` sloped by ``FLIGHT_SLOPE_RAD`` (:mod:`.up`) (stairs rise 23–39°; no ramp is that
    steep) that spans two risers in height; d = its height span; Q_3[i, i]. A horizontal A above
    the ground (``ABOVE_GROUND_M``) and above C whose far (upper image) edge is free
    (:attr:`Patch.free_top`: the surface ends there in space) is no tread: a tread of a stairway
    going up meets the next riser at its far edge (a low box's top, a riser's height above the
    floor, does not; the treads of a stairway going down, below the ground, do end in depth edges).
HLF-4, parallelepiped-shape (box): A adjacent and perpendicular to B, meeting at a convex edge
    (each lies behind the other's plane), both at least ``FACE_M`` across (a table top's 3 cm
    edge, or a doorway jamb's 10–12 cm reveal, is no box face). Vector [O, A, H]. Our addition
    for a box seen from below its top (a cane's camera before a stack of boxes sees only their
    fronts): a vertical face at least ``FACE_M`` across, standing on the ground (lowest point
    below ``STANDING_M``), resting on a horizontal patch (its lower edge, the 2nd percentile of
    its heights, within ``REST_GAP_M`` of it and within ``OVERHANG_M`` of it horizontally: the top
    of the box below it in a stack) or with its foot below the view (:attr:`Patch.bottom_cut`:
    its lower edge is the image's bottom border, so whether it stands on something is not seen;
    a box close to a cane camera pitched a few degrees down, or below a head camera), lower than ``DOOR_BAND_M``'s top, whose upper edge is free
    (:attr:`Patch.free_top`), or at most ``BOX_SIDE_M`` wide with a free left or right edge
    (:attr:`Patch.free_sides`: a box seen face-on from close by, its top above the image, or a
    stack's front whose top is cut by the image), and not hanging over a horizontal patch B (HLF-5
    with d2 below ``OVERHANG_M`` and A's lower edge — the 2nd percentile of its heights — at least
    ``REST_GAP_M`` above B: a monitor's screen 12 cm above its desk also has free edges, while a
    box face resting on the floor is side-above it too, 2–5 cm up by the range noise), nor
    co-planar with distance d (HLF-1: a piece of a wall beside a doorway, whose free side is the
    opening's jamb, not a box's edge); Q_4[i, i].
    "Hanging over" also keeps A from being a riser (HLF-3).
HLF-5, side-above with distances d1, d2 (monitor): vertical A entirely above horizontal B;
    d1 = A's projection-distance to B (m; ``ABOVE_D1_M``: from 2 cm, as a screen's stand reaches
    within a few centimetres of its desk), d2 = the minimum horizontal distance between A's
    points projected onto B and B's points (m).
HLF-6, above-with-distance d (table): horizontal A above a parallel horizontal B (the largest
    one below, preferring those onto whose hull A projects: projection-overlap-rate > 0; usually
    the ground); d = parallel-distance (the height). When no lower patch is seen, B is the ground
    plane, its height measured (on ``floor`` or a ground patch), bounded (below the feet of the
    walls, :func:`.up.ground_height`) or assumed (the configured camera height: a cane camera held
    level over a table sees neither the floor nor the wall's foot behind the table), and d = A's
    height above it. The door band
    of HLF-1 needs a measured ground (a bound may be a metre off: the lowest part of the wall in
    view is then searched).

The paper calls the HLFs mutually exclusive; here a patch may have several HLFs with different
partners (the GMM-PC picks among them), except that a step-shape explains a convex edge and a
height above a lower tread (HLF-3 suppresses HLF-4 and HLF-6). A box top and a table top with
its apron both have a convex edge above the ground: both get HLF-4 and HLF-6 vectors. The patch
the ground height was measured on (``ground_index``) is the ground the user stands on: it has no
step-shape of its own (it may still be C of the first tread's; without this the landing at the
top of a stairway going down is a step-shape with the first tread, and the stairway object is
mostly ground). The ranges of d below are this implementation's (broad) choice; the GMMs do
the fine discrimination.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .llf import LLF
from .patches import Patch, plane_basis
from .up import FLIGHT_AREA_M2, FLIGHT_SLOPE_RAD

__all__ = ["HLF_NAMES", "HLF_DIMS", "HlfResult", "extract_hlf"]

HLF_NAMES = {
    1: "co-planar with distance d",
    2: "parallel face-to-face with distance d",
    3: "step-shape with distance d",
    4: "parallelepiped-shape",
    5: "side-above with distance d1 and d2",
    6: "above-with-distance d",
}
#: dimension D of each HLF vector (the BF vector [O, A, H] has 3).
HLF_DIMS = {1: 4, 2: 4, 3: 4, 4: 3, 5: 5, 6: 4}

VERTICAL_RAD = np.radians(70.0)
HORIZONTAL_RAD = np.radians(20.0)
DOOR_BAND_M = (0.1, 1.9)
DOOR_GAP_M = (0.4, 2.0)
HALL_WIDTH_M = (0.6, 4.0)
STEP_NEAR_M = 0.45
STEP_RISE_M = (0.08, 0.30)
STEP_RUN_M = (0.15, 0.50)
CONVEX_M = 0.02
FACE_M = 0.15
BOX_SIDE_M = 1.15
OVERHANG_M = 0.1
REST_GAP_M = 0.08
ABOVE_GROUND_M = 0.04
STANDING_M = 0.15
ABOVE_D1_M = (0.02, 0.6)
ABOVE_D2_M = 0.6
TABLE_D_M = (0.25, 1.6)
GAP_BIN_M = 0.05
LOW_BAND_M = 0.8


@dataclass
class HlfResult:
    """Per patch i: ``vectors[i]`` {t: HLF-t vector}; ``Q`` (6, N, N) bool, Q[t−1, i, j] when P_j
    takes part in P_i's HLF-t; ``door_centres`` {i: level-frame (x, y) of the opening of P_i's
    HLF-1}."""

    vectors: list[dict[int, np.ndarray]]
    Q: np.ndarray
    door_centres: dict[int, np.ndarray] = field(default_factory=dict)


def _internal_gap(p: Patch, ground_measured: bool) -> tuple[float, np.ndarray] | None:
    """(width, level (x, y) centre) of the widest gap between coplanar parts of a vertical
    patch in the door band (``DOOR_BAND_M`` above a measured ground; else, the heights being
    a guess, the patch's lowest ``LOW_BAND_M``: the lowest visible part of a wall is below a
    lintel, the camera being lower than a door), or None."""
    z = p.points[:, 2]
    lo, hi = DOOR_BAND_M if ground_measured else (z.min(), z.min() + LOW_BAND_M)
    band = p.points[(z > lo) & (z < hi)]
    if len(band) < 20:
        return None
    axis = plane_basis(p.normal)[0]
    s = band @ axis
    lo = s.min()
    bins = np.bincount(((s - lo) / GAP_BIN_M).astype(int))
    occupied = np.flatnonzero(bins >= 2)
    if occupied.size < 2:
        return None
    runs = np.diff(occupied) - 1
    k = int(np.argmax(runs))
    width = runs[k] * GAP_BIN_M
    if not (DOOR_GAP_M[0] <= width <= DOOR_GAP_M[1]):
        return None
    centre_s = lo + (occupied[k] + 1 + runs[k] / 2) * GAP_BIN_M
    # the point of the plane at that position along the wall (level frame, horizontal)
    on_plane = -p.offset * p.normal
    centre = on_plane + (centre_s - on_plane @ axis) * axis
    return float(width), centre[:2]


def _xy_distances(a: Patch, b: Patch) -> np.ndarray:
    """Horizontal distances (m) between the two patches' sample points (|a|, |b|)."""
    return np.linalg.norm(a.sample[:, None, :2] - b.sample[None, :, :2], axis=-1)


def _xy_gap(a: Patch, b: Patch) -> float:
    """The least horizontal distance (m) between the two patches' sample points."""
    return float(np.min(_xy_distances(a, b)))


def _closest_midpoint(a: Patch, b: Patch) -> np.ndarray:
    d = _xy_distances(a, b)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    return 0.5 * (a.sample[i, :2] + b.sample[j, :2])


def _rests_on_horizontal(i: int, a: Patch, bottom: float, patches: list[Patch], horizontal: list[bool], llf) -> bool:
    """Whether the vertical patch ``a`` (index ``i``, lower edge at height ``bottom``, m) rests on a
    horizontal patch: its lower edge within REST_GAP_M of it, touching it (a box face on the top
    of the box below it in a stack)."""
    return any(j != i and horizontal[j] and llf.is_perpendicular[i, j] and abs(bottom - b.centroid[2]) < REST_GAP_M
               and _xy_gap(a, b) < OVERHANG_M for j, b in enumerate(patches))


def _overlap_along(a: Patch, b: Patch) -> float:
    """Length (m) over which two parallel vertical patches overlap along their horizontal axis."""
    axis = plane_basis(a.normal)[0]
    sa, sb = a.sample @ axis, b.sample @ axis
    return float(min(sa.max(), sb.max()) - max(sa.min(), sb.min()))


def extract_hlf(patches: list[Patch], llf: LLF, ground_index: int | None, ground_source: str) -> HlfResult:
    """Detect the six HLFs of every patch (see the module docstring); ``ground_index`` is the
    patch the ground height was measured on (None when none was), ``ground_source`` where the
    ground's height came from (:func:`.up.ground_height`)."""
    ground_measured = ground_source in ("floor", "patch")
    n = len(patches)
    Q = np.zeros((6, n, n), bool)
    vectors: list[dict[int, np.ndarray]] = [{} for _ in range(n)]
    door_centres: dict[int, np.ndarray] = {}
    vertical = [p.O > VERTICAL_RAD for p in patches]
    horizontal = [p.O < HORIZONTAL_RAD for p in patches]
    D, L = llf.plane_distance, llf.parallel_distance
    for i, a in enumerate(patches):
        bf = a.bf
        found: dict[int, tuple[float, ...]] = {}
        overhangs = False
        bottom = None
        if vertical[i]:
            # HLF-1: coplanar, not adjacent
            best = None
            for j, b in enumerate(patches):
                if j != i and vertical[j] and llf.is_coplanar[i, j] and not llf.is_adjacent[i, j]:
                    if DOOR_GAP_M[0] <= D[i, j] <= DOOR_GAP_M[1]:
                        Q[0, i, j] = True
                        if best is None or D[i, j] < D[i, best]:
                            best = j
            if best is not None:
                found[1] = (D[i, best],)
                door_centres[i] = _closest_midpoint(a, patches[best])
            else:
                gap = _internal_gap(a, ground_measured)
                if gap is not None:
                    Q[0, i, i] = True
                    found[1] = (gap[0],)
                    door_centres[i] = gap[1]
            # HLF-2: parallel face-to-face
            best = None
            for j, b in enumerate(patches):
                if (j != i and vertical[j] and llf.is_parallel[i, j] and not llf.is_coplanar[i, j]
                        and a.normal @ b.normal < -0.8 and HALL_WIDTH_M[0] <= L[i, j] <= HALL_WIDTH_M[1]
                        and _overlap_along(a, b) > 0.2):
                    Q[1, i, j] = True
                    if best is None or b.A > patches[best].A:
                        best = j
            if best is not None:
                found[2] = (L[i, best],)
            # HLF-5: side-above a horizontal patch
            best = None
            for j, b in enumerate(patches):
                if j != i and horizontal[j] and llf.is_perpendicular[i, j]:
                    d1 = a.min_height - b.centroid[2]
                    if not (ABOVE_D1_M[0] <= d1 <= ABOVE_D1_M[1]):
                        continue
                    d2 = _xy_gap(a, b)
                    if d2 <= ABOVE_D2_M:
                        Q[4, i, j] = True
                        if best is None or d1 < best[1]:
                            best = (j, d1, d2)
            # its lower edge: the 2nd percentile of its heights (a monitor's stand, a few pixels,
            # is not it)
            bottom = float(np.percentile(a.points[:, 2], 2))
            if best is not None:
                found[5] = (best[1], best[2])
                # a vertical patch hanging over a horizontal one B (a monitor's screen over its
                # desk: its lower edge clear of B by REST_GAP_M) is neither a riser (a riser stands
                # on the tread below it) nor a box face
                overhangs = best[2] < OVERHANG_M and bottom - patches[best[0]].centroid[2] >= REST_GAP_M
        # HLF-3: step-shape (not the ground the user stands on)
        best = None
        for j, b in enumerate(patches):
            if j == i or i == ground_index or overhangs or not llf.is_parallel[i, j] or D[i, j] > STEP_NEAR_M:
                continue
            if horizontal[i] and horizontal[j]:
                d = abs(a.centroid[2] - b.centroid[2])
                # a tread above the ground and above C is a stairway's going up: its far edge joins
                # the next riser; a far edge that is a depth edge ends the surface (a low box's top)
                ok = STEP_RISE_M[0] <= d <= STEP_RISE_M[1] and not (a.free_top and a.centroid[2] > b.centroid[2] and a.centroid[2] > ABOVE_GROUND_M)
            elif vertical[i] and vertical[j]:
                d = L[i, j]
                rise = abs(a.centroid[2] - b.centroid[2])
                tread = any(horizontal[k] and llf.is_adjacent[i, k] and llf.is_adjacent[j, k] for k in range(n))
                ok = (tread and a.normal @ b.normal > 0.9 and STEP_RUN_M[0] <= d <= STEP_RUN_M[1]
                      and STEP_RISE_M[0] <= rise <= 2 * STEP_RISE_M[1])
            else:
                ok = False
            if ok:
                Q[2, i, j] = True
                if best is None or D[i, j] < best[1]:
                    best = (d, D[i, j])
        if best is None and FLIGHT_SLOPE_RAD[0] <= a.O <= FLIGHT_SLOPE_RAD[1] and a.A >= FLIGHT_AREA_M2:
            rise = float(a.H - a.min_height)
            if rise >= 2 * STEP_RISE_M[0]:  # a flight whose treads blur into one slope
                Q[2, i, i] = True
                best = (rise, 0.0)
        if best is not None:
            found[3] = (best[0],)
        # HLF-4: convex perpendicular edge
        if 3 not in found:
            for j, b in enumerate(patches):
                if (j != i and llf.is_adjacent[i, j] and llf.is_perpendicular[i, j]
                        and a.size.min() >= FACE_M and b.size.min() >= FACE_M):
                    if a.distance_to_plane(b.centroid) < -CONVEX_M and b.distance_to_plane(a.centroid) < -CONVEX_M:
                        Q[3, i, j] = True
            if (not Q[3, i].any() and vertical[i] and not overhangs and 1 not in found and (a.free_top or (a.free_sides and a.size[0] <= BOX_SIDE_M))
                    and a.size.min() >= FACE_M and a.H < DOOR_BAND_M[1]
                    and (a.min_height < STANDING_M or a.bottom_cut or _rests_on_horizontal(i, a, bottom, patches, horizontal, llf))):
                Q[3, i, i] = True
            if Q[3, i].any():
                found[4] = ()
        # HLF-6: above a lower horizontal patch
        if horizontal[i] and 3 not in found:
            best = None
            for j, b in enumerate(patches):
                if j == i or not horizontal[j]:
                    continue
                d = a.centroid[2] - b.centroid[2]
                if TABLE_D_M[0] <= d <= TABLE_D_M[1]:
                    Q[5, i, j] = True
                    key = (llf.projection_overlap_rate[i, j] > 0, b.A)
                    if best is None or key > best[0]:
                        best = (key, j)
            if best is not None:
                found[6] = (a.centroid[2] - patches[best[1]].centroid[2],)
            elif ground_index != i and TABLE_D_M[0] <= a.centroid[2] <= TABLE_D_M[1]:
                if ground_index is not None:
                    Q[5, i, ground_index] = True
                found[6] = (a.centroid[2],)
        vectors[i] = {t: np.concatenate([bf, np.asarray(extra, float)]) for t, extra in found.items()}
    return HlfResult(vectors, Q, door_centres)
