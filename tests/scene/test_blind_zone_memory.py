"""free-space's blind-zone memory (``memory_s``): obstacles seen earlier that are now under the
image's bottom edge still bound the polygon when a ``pose`` keeps the absolute frame fixed."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.geometry as sg

from navaid import State
from navaid.metrics.polygon import polygon_camera_to_world

sim = pytest.importorskip("navaid_plugins.sim", reason="the sim sensor")

from navaid_plugins.free_space import FreeSpacePlugin  # noqa: E402
from navaid_plugins.free_space.boxes import box_corners, floor_box  # noqa: E402
from navaid_plugins.free_space.memory import BlindZoneMemory  # noqa: E402
from navaid_plugins.manhattan_floor import ManhattanFloor  # noqa: E402
from navaid_plugins.truth_metrics import iou_and_unsafe_fraction  # noqa: E402

def _box(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """The axis-aligned floor box [x0, x1] × [y0, y1]: (4, 2) corners, the first lo, the third hi."""
    return box_corners(np.array([x0, y0]), np.array([x1, y1]))


def _floor(x0: float, x1: float, y0: float = -1.5, y1: float = 1.5) -> np.ndarray:
    """Floor points (absolute x, y) every 5 cm over [x0, x1] × [y0, y1]: what the frame sees."""
    x, y = np.meshgrid(np.arange(x0, x1, 0.05), np.arange(y0, y1, 0.05))
    return np.column_stack([x.ravel(), y.ravel()])


def test_a_box_under_the_image_is_remembered_until_the_horizon():
    memory = BlindZoneMemory(horizon_s=3.0)
    origin = np.array([0.0, 0.0])
    # seen 2 m ahead with the floor from 1.9 m on: nothing remembered from earlier yet
    assert memory.update(0.0, [_box(2.0, 2.3, -0.15, 0.15)], _floor(1.9, 4.5), origin, 10.0) == []
    # 1 m on, the box is under the image (the floor now seen from 2.9 m): it still bounds the polygon
    hidden = memory.update(1.0, [], _floor(2.9, 5.5), np.array([1.0, 0.0]), 10.0)
    assert len(hidden) == 1 and np.allclose(hidden[0][0], [2.0, -0.15]) and np.allclose(hidden[0][2], [2.3, 0.15])
    assert len(memory.update(3.0, [], _floor(3.0, 5.5), np.array([1.1, 0.0]), 10.0)) == 1
    assert memory.update(3.1, [], _floor(3.0, 5.5), np.array([1.1, 0.0]), 10.0) == []  # seen 3.1 s ago


def test_a_box_is_forgotten_where_the_floor_is_seen_or_when_seen_again():
    memory = BlindZoneMemory(horizon_s=3.0, tolerance_m=0.1)
    origin = np.array([0.0, 0.0])
    memory.update(0.0, [_box(2.0, 2.3, -0.15, 0.15)], _floor(1.9, 4.5), origin, 10.0)
    # the frame sees floor where the box was (it moved, or was an unseen floor's edge): forgotten
    assert memory.update(0.1, [], _floor(1.9, 4.5), origin, 10.0) == []
    assert len(memory) == 0
    around = np.concatenate([_floor(1.9, 1.95), _floor(2.4, 4.5)])  # the floor around the box
    memory.update(0.2, [_box(2.0, 2.3, -0.15, 0.15)], around, origin, 10.0)
    # seen again a few cm off: one remembered box, not two: the new one grown to the old extent
    grown = memory.update(0.3, [_box(2.04, 2.33, -0.12, 0.17)], around, origin, 10.0)
    assert len(memory) == 1
    assert len(grown) == 1 and np.allclose(grown[0][0], [2.0, -0.15]) and np.allclose(grown[0][2], [2.33, 0.17])


def test_a_box_whose_end_leaves_the_image_frame_by_frame_keeps_its_extent():
    """Walking up to a box, its near face's left end leaves the image 4 cm a frame: each frame's
    box matches the remembered one, and the remembered extent stays (cluttered seed 9's box
    stack had shrunk 0.3 m that way, 1 % unsafe)."""
    memory = BlindZoneMemory(horizon_s=3.0, tolerance_m=0.1)
    floor = _floor(1.5, 1.9)
    memory.update(0.0, [_box(2.0, 2.6, 1.0, 1.1)], floor, np.array([0.0, 0.0]), 10.0)
    for k in range(1, 11):
        bounding = memory.update(0.1 * k, [_box(2.0 + 0.04 * k, 2.6, 1.0, 1.1)], floor, np.array([0.05 * k, 0.0]), 10.0)
        lo = min(b[0][0] for b in bounding)
        assert lo == pytest.approx(2.0), (k, bounding)


def test_a_riser_keeps_its_whole_width_when_its_ends_go_under_the_image():
    memory = BlindZoneMemory(horizon_s=3.0, tolerance_m=0.1)
    memory.update(0.0, [_box(2.0, 2.15, -0.85, 0.85)], _floor(1.9, 2.0), np.array([0.0, 0.0]), 10.0)
    # nearer, only the middle 1.1 m is in the image (the ends under its bottom corners)
    hidden = memory.update(0.5, [_box(2.0, 2.15, -0.55, 0.55)], _floor(1.6, 2.0, -0.5, 0.5), np.array([0.5, 0.0]), 10.0)
    assert len(hidden) == 1 and np.allclose(hidden[0][0], [2.0, -0.85]) and np.allclose(hidden[0][2], [2.15, 0.85])



def _turned_box(centre, size, angle_deg: float) -> np.ndarray:
    """The floor box (minimum-area rectangle, no margin) of a box ``size`` (m) turned ``angle_deg``
    about ``centre``: what free-space makes of a turned box's points."""
    a = np.deg2rad(angle_deg)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    s, t = np.meshgrid(np.linspace(-0.5, 0.5, 9) * size[0], np.linspace(-0.5, 0.5, 9) * size[1])
    xy = np.asarray(centre) + s.reshape(-1, 1) * u + t.reshape(-1, 1) * v
    return floor_box(xy, xy.min(axis=0), xy.max(axis=0), 0.0)


def test_a_turned_box_is_remembered_as_turned_and_replaced_when_seen_again():
    """A box turned 30°: its axis-aligned bounds hold floor the frame sees in front of it, which
    must not make it forgotten; seen again shifted along its own edge, the new rectangle
    replaces it, not grown (a cover of two turned rectangles along one's edges would grow frame
    by frame) and not widened to an axis-aligned union."""
    memory = BlindZoneMemory(horizon_s=3.0, tolerance_m=0.1)
    box = _turned_box((2.5, 0.0), (0.8, 0.4), 30.0)
    assert not np.allclose(box.min(axis=0), box[0])  # a turned rectangle, not axis-aligned
    origin = np.array([0.0, 0.0])
    floor = _floor(1.0, 4.0)
    floor = floor[~shapely.contains_xy(sg.Polygon(box).buffer(0.05), floor[:, 0], floor[:, 1])]
    memory.update(0.0, [box], floor, origin, 10.0)
    # the camera now sees the floor all around the box but not under it: it is still remembered
    assert len(memory.update(0.1, [], floor, origin, 10.0)) == 1
    shifted = box + 0.05 * (box[1] - box[0]) / np.linalg.norm(box[1] - box[0])
    assert memory.update(0.2, [shifted], floor, origin, 10.0) == []  # the frame's own box bounds the polygon
    assert len(memory) == 1
    hidden = memory.update(0.3, [], floor, origin, 10.0)
    assert len(hidden) == 1 and np.allclose(hidden[0], shifted)


def test_a_box_the_user_stands_in_does_not_bound_the_polygon():
    memory = BlindZoneMemory(horizon_s=3.0)
    memory.update(0.0, [_box(1.0, 1.4, -0.2, 0.2)], _floor(1.9, 4.5), np.array([0.0, 0.0]), 10.0)
    # the user's floor point inside the remembered box (a false obstacle, or one stepped over):
    # bounding the polygon with it would leave no polygon; it stays remembered but is not returned
    assert memory.update(0.1, [], _floor(3.0, 5.0), np.array([1.2, 0.0]), 10.0) == []
    # once the user has left it, it bounds the polygon again
    assert len(memory.update(0.2, [], _floor(3.5, 5.5), np.array([1.6, 0.0]), 10.0)) == 1


def test_a_box_guessed_under_the_view_gives_way_only_to_a_box_whose_near_side_is_seen():
    """A box grown under the image's bottom edge towards the user (``guessed``) is a guess: a box
    of a later frame that meets it and whose near side is seen (``whole``) replaces it (cluttered
    seed 2's look-around: kept, the guess cut the median IoU from 0.94 to 0.82); one whose near
    side the view does not show (beside the image: corridor seed 79's 0.97 m box, in front of the
    guessed 0.41 m one) leaves it, as a frame that shows nothing of it does."""
    memory = BlindZoneMemory(horizon_s=3.0)
    origin = np.array([0.0, 0.0])
    guess = _box(0.3, 1.6, -0.8, -0.55)
    assert memory.update(0.0, [guess], _floor(2.0, 4.5), origin, 10.0, guessed=[True], whole=[False]) == []
    # nothing of it in view, then only a box cut by the image's side that meets it: still bounds
    assert len(memory.update(0.1, [], _floor(2.1, 4.5), origin, 10.0)) == 1
    cut_beside = _box(0.95, 1.1, -0.7, -0.58)
    kept = memory.update(0.2, [cut_beside], _floor(2.1, 4.5), origin, 10.0, guessed=[False], whole=[False])
    assert any(np.allclose(b, guess) for b in kept)
    # the obstacle seen with its near side in view: the guess is forgotten, the seen box stays
    seen = _box(1.2, 1.6, -0.8, -0.55)
    left = memory.update(0.3, [seen], _floor(2.1, 4.5), origin, 10.0, guessed=[False], whole=[True])
    assert len(left) == 1 and np.allclose(left[0], cut_beside)  # remembered, not seen again
    assert len(memory) == 2


def _scores(memory_s: float, frames: int | None = 50, scene: str = "cluttered", seed: int = 5) -> tuple[list[float], list[float]]:
    """Sensed IoUs and unsafe fractions of a straight walk (by default cluttered seed 5's, where a
    0.23 m box goes under the image's bottom edge from frame 37 on; ``frames`` None: the whole
    walk) with the sim's true motion as the odometry pose."""
    sensor = sim.SimSensor(sim.SimConfig(scene=scene, seed=seed, trajectory="straight", frames=frames, depth_max=4.5))
    sensor.open()
    mf, fs = ManhattanFloor(), FreeSpacePlugin(FreeSpacePlugin.Config(sensed_depth_m=4.5, memory_s=memory_s))
    mf.open()
    fs.open()
    iou, unsafe, T0 = [], [], None
    try:
        while (frame := sensor.read()) is not None:
            T = np.asarray(frame.truth["world_from_camera"])
            T0 = T if T0 is None else T0
            state = State(frame)
            state.set("pose", np.linalg.inv(T0) @ T)
            for plugin in (mf, fs):
                for k, v in (plugin.process(state) or {}).items():
                    state.set(k, v)
            poly = polygon_camera_to_world(state.free_space.polygon_camera, T)
            scores = iou_and_unsafe_fraction(poly, np.asarray(frame.truth["free_space_sensed_abs"]))
            iou.append(scores[0])
            unsafe.append(scores[1])
    finally:
        sensor.close()
    return iou, unsafe


@pytest.mark.slow
def test_a_low_box_under_the_image_stays_out_of_the_polygon():
    without = _scores(0.0)[1]
    with_memory = _scores(3.0)[1]
    assert len(with_memory) == 50
    assert max(without[37:]) > 0.05, np.round(without, 3).tolist()  # per frame, the box is inside
    assert max(with_memory) <= 0.01, np.round(with_memory, 3).tolist()


@pytest.mark.slow
def test_a_box_whose_top_the_view_cuts_stays_out_while_it_goes_out_of_view():
    """Corridor seed 79: a 0.41 m box beside the start of which only the far 3 cm of its top come
    into view (frames 2–3), before it leaves the view; its box, grown under the image's bottom
    edge towards the user, is remembered (was: 1.2 % of the polygon unsafe in frames 2–5)."""
    unsafe = _scores(3.0, frames=12, scene="corridor", seed=79)[1]
    assert max(unsafe) <= 0.01, np.round(unsafe, 4).tolist()


@pytest.mark.slow
def test_a_top_cut_by_the_view_does_not_reach_over_what_was_seen_before_it():
    """Stairs-up seed 3's whole walk, to the foot of its stairs: in its last frames a tread 0.58–
    0.68 m up is seen at the image's bottom edge, its near side 1.3 m ahead. Grown to the user's
    body, it reached over the lower steps and the floor before them, all seen from farther off:
    the polygon shrank to 0.3 m (IoU 0.16 at frame 160). It now stops at the steps remembered in
    its way."""
    iou, unsafe = _scores(3.0, frames=None, scene="stairs-up", seed=3)
    assert len(iou) > 150
    assert min(iou[150:]) >= 0.7, np.round(iou[150:], 3).tolist()
    assert np.percentile(unsafe, 99) <= 0.01
