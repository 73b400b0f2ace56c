"""Bootstrap pose-change uncertainty (CRC paper §IV.B)."""

from __future__ import annotations

import numpy as np

from navaid_plugins.vro_ficp.geometry import make_pose, so3_exp, transform_points
from navaid_plugins.vro_ficp.uncertainty import bootstrap_sample_size, bootstrap_sigmas, information_from_sigmas


def test_sample_size_is_the_papers():
    assert bootstrap_sample_size(20) == 15  # 0.75 N
    assert bootstrap_sample_size(53) == 39
    assert bootstrap_sample_size(54) == 40
    assert bootstrap_sample_size(500) == 40  # capped at 40
    assert bootstrap_sample_size(4) == 3


def _spread(n: int, seed: int, noise: float = 0.01) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = make_pose(so3_exp([0.02, -0.05, 0.01]), [0.05, 0.0, 0.1])
    q = rng.uniform(-1, 1, (n, 3)) + [0, 0, 2.5]
    p = transform_points(T, q) + rng.normal(0, noise, (n, 3))
    return bootstrap_sigmas(p, q, rng)


def test_spread_shrinks_as_inliers_grow():
    """More inliers → larger K (up to 40) → a smaller spread of the resampled poses."""
    counts = [8, 16, 32, 53]
    sig = np.array([[_spread(n, seed) for seed in range(12)] for n in counts])  # (4, 12, 6)
    rot = np.median(np.linalg.norm(sig[:, :, :3], axis=2), axis=1)
    trans = np.median(np.linalg.norm(sig[:, :, 3:], axis=2), axis=1)
    assert np.all(np.diff(rot) < 0), rot
    assert np.all(np.diff(trans) < 0), trans
    # from K = 6 to K = 39 the standard deviation falls roughly as 1/√K: by more than 2×
    assert rot[0] > 2 * rot[-1] and trans[0] > 2 * trans[-1]


def test_spread_scales_with_the_noise():
    small = np.median([np.linalg.norm(_spread(60, s, 0.002)[3:]) for s in range(8)])
    large = np.median([np.linalg.norm(_spread(60, s, 0.02)[3:]) for s in range(8)])
    assert 5 < large / small < 20


def test_information_is_the_inverse_diagonal_of_the_variances():
    sig = np.array([0.01, 0.02, 0.03, 0.004, 0.005, 0.006])
    omega = information_from_sigmas(sig)
    np.testing.assert_allclose(np.diag(omega), 1 / sig**2)
    assert np.count_nonzero(omega - np.diag(np.diag(omega))) == 0
