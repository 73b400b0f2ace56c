"""Image line segments for the Manhattan vanishing points: LSD's pieces of one edge joined, and
edges found in colour that gray does not show."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import Intrinsics

manhattan = pytest.importorskip("navaid_plugins.manhattan_floor.manhattan", reason="manhattan-floor (opencv)")


def test_pieces_of_one_line_are_joined_and_counted_once():
    pieces = np.array([
        [0.0, 100.0, 30.0, 100.5],  # three pieces of one edge, with gaps of 5 and 10 px
        [35.0, 100.6, 60.0, 101.0],
        [70.0, 101.2, 100.0, 101.7],
        [40.0, 100.7, 55.0, 100.9],  # the same edge again (another channel): no extra length
        [0.0, 120.0, 30.0, 120.0],  # parallel, 20 px away: another line
        [130.0, 102.2, 160.0, 102.7],  # on the line but 30 px beyond its end: too far
        [0.0, 0.0, 30.0, 10.0],  # another direction
    ])
    joined, lengths = manhattan.merge_collinear(pieces)
    assert len(joined) == 4
    edge = int(np.argmax(lengths))
    # the pieces cover 0–30, 35–60 and 70–100 px along the edge
    assert lengths[edge] == pytest.approx(85.0, abs=0.5)
    assert joined[edge][[0, 2]].min() == pytest.approx(0.0, abs=0.5)
    assert joined[edge][[0, 2]].max() == pytest.approx(100.0, abs=0.5)
    others = np.sort(np.delete(lengths, edge))
    assert others == pytest.approx(np.sort([30.0, 30.0, np.hypot(30.0, 10.0)]), abs=0.1)


def test_an_edge_of_equal_luminance_is_found_in_colour():
    """A blue wall above a grey floor of the same luminance: gray shows no edge, CIE b* does."""
    h, w = 240, 320
    image = np.empty((h, w, 3), np.uint8)
    image[: h // 2] = (90, 130, 200)  # luminance 0.299 R + 0.587 G + 0.114 B ≈ 126
    image[h // 2 :] = (126, 126, 126)
    k = Intrinsics(width=w, height=h, fx=300.0, fy=300.0, cx=(w - 1) / 2, cy=(h - 1) / 2)
    gray = (0.299 * image[..., 0] + 0.587 * image[..., 1] + 0.114 * image[..., 2]).round().astype(np.uint8)
    assert len(manhattan.detect_lines(gray, k, 1.0, 20.0).lengths) == 0
    lines = manhattan.detect_lines(image, k, 1.0, 20.0)
    assert lines.lengths.max() > 0.9 * w
    # the horizontal image line through the principal point's row: its projection plane's normal is ±y
    assert abs(lines.normals[np.argmax(lines.lengths)][1]) > 0.999
