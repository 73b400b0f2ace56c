"""The issue's real-data bar: on the SR4000 frames of ``slam_matlab_VRO_Translation/Y1`` (a floor,
a wall and stacked cardboard boxes; VCU, internal testing only: read from ../shared/data, never
copied) the ground, the wall and the boxes (parallelepiped) are recognised.

Where the things are in these frames (seen in their amplitude images: the two stacked "DELL"
boxes stand 4.7 m ahead in image columns ~35–85 from the top row down to row ~60; the room's left
wall fills the image's left edge): the test checks that each recognised class is the right thing,
not just that the class name appears."""

from __future__ import annotations

import numpy as np
import pytest

from navaid_plugins.gmm_recognizer.model import load_model
from navaid_plugins.gmm_recognizer.recognizer import recognise

from .conftest import sr4000_frames

#: image region (rows, columns) of the box stack in the Y1 frames (176×144).
BOXES_ROWS, BOXES_COLS = (0, 64), (30, 90)


@pytest.fixture(scope="module")
def y1_analyses():
    clf = load_model()
    return [recognise(f, clf) for f in sr4000_frames()]


def _pixels(a, obj):
    pix = np.concatenate([a.patches[i].pixels for i in obj.patches])
    return pix // a.cloud.shape[1], pix % a.cloud.shape[1]


def test_ground_wall_and_boxes_are_recognised_on_every_y1_frame(y1_analyses):
    assert len(y1_analyses) == 4
    for a in y1_analyses:
        assert abs(a.level.camera_height - 0.54) < 0.05  # the cane's camera above the floor
        by_class = {}
        for o in a.objects:
            by_class.setdefault(o.cls, []).append(o)
        assert "ground" in by_class
        # the boxes: a parallelepiped whose pixels lie in the stack's image region, 4.7 m ahead
        boxes = []
        for o in by_class.get("parallelepiped", []):
            r, c = _pixels(a, o)
            inside = (r >= BOXES_ROWS[0]) & (r < BOXES_ROWS[1]) & (c >= BOXES_COLS[0]) & (c < BOXES_COLS[1])
            if inside.mean() > 0.8:
                boxes.append(o)
        assert boxes, "the box stack was not recognised"
        assert any(4.4 < o.distance < 5.0 and 0.8 < o.extent[2] < 1.5 for o in boxes)
        # the wall: a wall object of at least 0.5 m² outside the stack (the room's left wall)
        walls = [o for o in by_class.get("wall", []) if sum(a.patches[i].A for i in o.patches) > 0.5]
        assert walls and all(np.median(_pixels(a, o)[1]) < BOXES_COLS[0] for o in walls)
