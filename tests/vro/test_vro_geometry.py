"""Arun's SVD fit (CRC paper eq. 1) and RANSAC on known transforms."""

from __future__ import annotations

import numpy as np
import pytest

from navaid_plugins.vro_ficp.geometry import arun, make_pose, rotation_angle, so3_exp, so3_log, transform_points
from navaid_plugins.vro_ficp.vro import ransac_arun


def _random_pose(rng: np.random.Generator, max_angle: float = np.pi / 2, max_shift: float = 2.0) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return make_pose(so3_exp(axis * rng.uniform(0, max_angle)), rng.uniform(-max_shift, max_shift, 3))


def _errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    E = np.linalg.inv(T_true) @ T_est
    return float(np.linalg.norm(E[:3, 3])), float(rotation_angle(E[:3, :3]))


@pytest.mark.parametrize("seed", range(5))
def test_arun_recovers_exact_transforms(seed):
    rng = np.random.default_rng(seed)
    T = _random_pose(rng, max_angle=3.0)
    q = rng.uniform(-2, 2, (30, 3)) + [0, 0, 3]
    p = transform_points(T, q)
    est = arun(p, q)
    np.testing.assert_allclose(est, T, atol=1e-9)


@pytest.mark.parametrize("noise", [0.002, 0.01, 0.03])
def test_arun_error_follows_the_noise(noise):
    """With isotropic noise σ on N points spread over ~2 m, the fit error is of order σ/√N."""
    rng = np.random.default_rng(1)
    trans, rot = [], []
    for _ in range(40):
        T = _random_pose(rng)
        q = rng.uniform(-1, 1, (100, 3)) + [0, 0, 3]
        p = transform_points(T, q) + rng.normal(0, noise, (100, 3))
        dt, dr = _errors(arun(p, q), T)
        trans.append(dt)
        rot.append(dr)
    # expected: translation ≈ σ·√3/√N ≈ 0.17σ, rotation ≈ σ/(0.6 m·√N) rad; allow a factor 3
    assert np.sqrt(np.mean(np.square(trans))) < 3 * 0.17 * noise * 1.5
    assert np.sqrt(np.mean(np.square(rot))) < 3 * noise / (0.6 * 10)
    assert np.sqrt(np.mean(np.square(trans))) > 0.02 * noise  # the noise is really there


def test_arun_returns_a_rotation_for_planar_points():
    """Coplanar points make the SVD's reflection case reachable; the fit must stay proper."""
    rng = np.random.default_rng(2)
    T = _random_pose(rng)
    q = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), np.full(50, 2.0)])
    p = transform_points(T, q) + rng.normal(0, 0.001, (50, 3))
    est = arun(p, q)
    assert np.linalg.det(est[:3, :3]) == pytest.approx(1.0)
    dt, dr = _errors(est, T)
    assert dt < 0.005 and dr < np.radians(0.5)


def test_so3_log_inverts_exp():
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = rng.normal(size=3)
        w *= rng.uniform(0, 3.0) / np.linalg.norm(w)
        np.testing.assert_allclose(so3_log(so3_exp(w)), w, atol=1e-9)


def test_ransac_rejects_wrong_matches():
    rng = np.random.default_rng(4)
    T = _random_pose(rng, max_angle=0.3, max_shift=0.3)
    q = rng.uniform(-1.5, 1.5, (120, 3)) + [0, 0, 3]
    p = transform_points(T, q) + rng.normal(0, 0.003, (120, 3))
    wrong = rng.choice(120, 48, replace=False)  # 40 % outliers
    p[wrong] += rng.uniform(-1, 1, (48, 3))
    result = ransac_arun(p, q, rng, threshold_m=0.02, iterations=200, min_inliers=10)
    assert result.T is not None
    found = np.flatnonzero(~result.inliers)
    assert set(found) <= set(wrong)  # no good match rejected...
    assert len(set(wrong) - set(found)) <= 2  # ...and (nearly) every wrong one caught
    dt, dr = _errors(result.T, T)
    assert dt < 0.005 and dr < np.radians(0.3)


def test_ransac_stops_early_on_clean_matches_and_still_finds_the_model():
    """With 90 % inliers a clean 3-point sample comes within a few hypotheses: the adaptive stop
    (Fischler & Bolles) draws one batch instead of the 200 allowed, and the fit is as good."""
    from navaid_plugins.vro_ficp.vro import BATCH

    rng = np.random.default_rng(6)
    T = _random_pose(rng, max_angle=0.3, max_shift=0.3)
    q = rng.uniform(-1.5, 1.5, (100, 3)) + [0, 0, 3]
    p = transform_points(T, q) + rng.normal(0, 0.003, (100, 3))
    p[:10] += rng.uniform(0.2, 1, (10, 3))
    one_batch = np.random.default_rng()
    one_batch.bit_generator.state = rng.bit_generator.state
    one_batch.integers(0, 100, size=(BATCH, 3))
    result = ransac_arun(p, q, rng, threshold_m=0.02, iterations=200, min_inliers=10)
    # RANSAC drew from rng exactly one batch of 3-point samples
    assert rng.bit_generator.state == one_batch.bit_generator.state
    assert not result.inliers[:10].any() and result.inliers[10:].sum() >= 88
    dt, dr = _errors(result.T, T)
    assert dt < 0.005 and dr < np.radians(0.3)


def test_ratio_matches_agrees_with_a_brute_force_ratio_test():
    from navaid_plugins.vro_ficp.features import ratio_matches

    rng = np.random.default_rng(7)
    b = rng.uniform(0, 100, (120, 128)).astype(np.float32)
    a = np.concatenate([b[:80] + rng.normal(0, 3, (80, 128)).astype(np.float32), rng.uniform(0, 100, (40, 128)).astype(np.float32)])
    pairs = ratio_matches(a, b, 0.8)
    expected = {}
    for i in range(len(a)):
        d = np.linalg.norm(b.astype(np.float64) - a[i], axis=1)
        j1, j2 = np.argsort(d)[:2]
        if d[j1] < 0.8 * d[j2] and (j1 not in expected or d[j1] < expected[j1][1]):
            expected[j1] = (i, d[j1])
    assert sorted(map(tuple, pairs.tolist())) == sorted((i, j) for j, (i, _) in expected.items())
    assert {(i, i) for i in range(80)} <= set(map(tuple, pairs.tolist()))
