"""Persistence and fading: first-order responses with separate on/off time constants."""

from __future__ import annotations

import numpy as np

from navaid_plugins.phosphene.temporal import Persistence


def test_instant_without_time_constants():
    p = Persistence()
    p.update(np.zeros(3), 0.0)
    np.testing.assert_array_equal(p.update(np.ones(3), 0.033), 1.0)


def test_rise_and_fall_follow_their_time_constants():
    p = Persistence(tau_on_s=0.1, tau_off_s=0.5)
    p.update(np.zeros(1), 0.0)
    b = p.update(np.ones(1), 0.1)  # one τ_on later
    assert np.isclose(b[0], 1 - np.exp(-1.0))
    for k in range(2, 60):
        b = p.update(np.ones(1), 0.1 * k)
    assert b[0] > 0.999
    t0 = 0.1 * 59
    b = p.update(np.zeros(1), t0 + 0.5)  # one τ_off later
    assert np.isclose(b[0], np.exp(-1.0), atol=1e-3)
