"""Sprite renderer: position, width in degrees, linearity; the pulse2percept grid convention."""

from __future__ import annotations

import numpy as np

from navaid_plugins.phosphene.phosphene_map import FWHM_PER_SIGMA, PhospheneMap
from navaid_plugins.phosphene.sprites import DisplayGeometry, SpriteRenderer


def test_one_phosphene_lands_where_and_as_wide_as_asked():
    display = DisplayGeometry.from_ranges((-5.0, 5.0), (-5.0, 5.0), 0.05)  # 201 × 201
    assert (display.width, display.height) == (201, 201)
    m = PhospheneMap(np.array([[1.0, 2.0]]), np.array([1.2]), (10.0, 10.0))
    img = SpriteRenderer(m, display, radius_sigma=4.0).render_float(np.array([1.0]))
    r, c = np.unravel_index(np.argmax(img), img.shape)
    assert (c, r) == (round((1.0 + 5.0) / 0.05), round((5.0 - 2.0) / 0.05))  # y up, row 0 at the top
    assert np.isclose(img.max(), 1.0, atol=1e-6)
    # the profile is the Gaussian whose full width at half maximum is 1.2°
    sigma = 1.2 / FWHM_PER_SIGMA
    for offset_px in (4, 10, 16):
        d = offset_px * 0.05
        assert np.isclose(img[r, c + offset_px], np.exp(-(d**2) / (2 * sigma**2)), atol=1e-5)
        assert np.isclose(img[r - offset_px, c], np.exp(-(d**2) / (2 * sigma**2)), atol=1e-5)
    above = np.flatnonzero(img[r] >= 0.5)
    assert abs((above[-1] - above[0] + 1) * 0.05 - 1.2) <= 0.05 + 1e-9


def test_rendering_is_linear_and_clips_only_in_uint8():
    display = DisplayGeometry.fitting(120, 90, (12.0, 9.0))
    rng = np.random.default_rng(0)
    m = PhospheneMap(rng.uniform(-5, 5, (50, 2)), np.full(50, 1.0), (12.0, 9.0))
    r = SpriteRenderer(m, display)
    a, b = rng.random(50), rng.random(50)
    np.testing.assert_allclose(r.render_float(a + b), r.render_float(a) + r.render_float(b), atol=1e-5)
    u8 = r.render(2 * a)
    assert u8.dtype == np.uint8 and u8.max() == 255
    np.testing.assert_array_equal(r.render(np.zeros(50)), 0)


def test_phosphenes_off_the_display_are_skipped():
    display = DisplayGeometry.fitting(64, 64, (10.0, 10.0))
    m = PhospheneMap(np.array([[0.0, 0.0], [40.0, 0.0], [5.2, 0.0]]), np.full(3, 1.0), (10.0, 10.0))
    r = SpriteRenderer(m, display)
    assert r.visible.tolist() == [True, False, True]
    img = r.render_float(np.ones(3))
    assert img[:, -1].max() > 0  # the one just past the edge still shows its tail
