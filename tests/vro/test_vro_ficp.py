"""FICP: point-to-plane ICP on a rendered room-and-box scene."""

from __future__ import annotations

import numpy as np
import pytest

from navaid import Frame, Intrinsics
from navaid_plugins.vro_ficp.ficp import conditioning, point_to_plane_icp, source_points, surface_samples
from navaid_plugins.vro_ficp.geometry import make_pose, rotation_angle, so3_exp
from navaid_plugins.vro_ficp.view import ViewSettings, build_view

from .scene import camera_pose, render_points

INTR = Intrinsics(176, 144, 220.0, 220.0, 87.5, 71.5)


def _view(T_world_camera: np.ndarray, index: int, noise: float = 0.0, seed: int = 0):
    points = render_points(T_world_camera)
    if noise:
        rng = np.random.default_rng(seed)
        r = np.linalg.norm(points, axis=2, keepdims=True)
        points = points * (1 + rng.normal(0, noise, r.shape) / r)  # range noise σ = noise (m)
    amplitude = np.full(points.shape[:2], 1000.0, np.float32)
    frame = Frame(index=index, timestamp=index / 30, intrinsics=INTR, amplitude=amplitude, points=points.astype(np.float32), confidence=np.ones(points.shape[:2], np.float32))
    return build_view(frame, ViewSettings(range_sigma_px=1.0 if noise else 0.0))


def _errors(T: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    E = np.linalg.inv(T_true) @ T
    return float(np.linalg.norm(E[:3, 3])), float(np.degrees(rotation_angle(E[:3, :3])))


@pytest.mark.parametrize("noise", [0.0, 0.005])
def test_icp_reduces_the_error_of_a_perturbed_alignment(noise):
    T_w_ref = camera_pose(0.0, 0.3, 0.8, 0.1, np.radians(20))
    T_w_cur = camera_pose(0.08, 0.32, 0.81, 0.13, np.radians(21))
    truth = np.linalg.inv(T_w_ref) @ T_w_cur
    ref, cur = _view(T_w_ref, 0, noise, 1), _view(T_w_cur, 1, noise, 2)
    perturbed = truth @ make_pose(so3_exp(np.radians([1.0, -1.5, 0.8])), [0.02, -0.015, 0.025])
    before_t, before_r = _errors(perturbed, truth)
    source, used_hull = source_points(surface_samples(cur), None, 1500, 0.15, 1e-2)
    assert not used_hull
    result = point_to_plane_icp(source, surface_samples(ref), perturbed, max_distance_m=0.1, iterations=20, min_conditioning=1e-4)
    after_t, after_r = _errors(result.T, truth)
    # from 3.5 cm and 2° to a few mm and hundredths of a degree (measured: 2-6 mm, 0.02-0.08°
    # over noise seeds; the grid samples next to the box's edges keep a small bias even on
    # exact data)
    assert after_t < 0.008
    assert after_r < 0.15
    assert after_t < before_t / 4 and after_r < before_r / 10
    assert result.overlap > 0.9


def test_icp_leaves_unconstrained_directions_at_the_initial_estimate():
    """A view of the floor alone constrains only height, pitch and roll; ICP must not invent the
    rest (it keeps the initial estimate's), while still correcting the constrained ones."""
    T_w_ref = camera_pose(0.5, 0.0, 0.8, 0.0, np.radians(80))  # looking almost straight down
    ref = _view(T_w_ref, 0)
    samples = surface_samples(ref)
    assert conditioning(samples.points, samples.normals) < 1e-3
    up = T_w_ref[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # the floor normal in the camera frame
    slide = T_w_ref[:3, :3].T @ np.array([0.03, 0.0, 0.0])  # along the floor: unconstrained
    init = make_pose(np.eye(3), slide + 0.02 * up)  # plus a 2 cm height error: constrained
    result = point_to_plane_icp(samples.points, samples, init, max_distance_m=0.1, iterations=20)
    t = result.T[:3, 3]
    assert abs(float(t @ up)) < 1e-3  # the height error is removed...
    np.testing.assert_allclose(t - (t @ up) * up, slide, atol=1e-3)  # ...the slide kept


def test_hull_points_are_used_only_when_they_constrain_every_motion():
    T_w = camera_pose(0.5, 1.0, 0.8, -0.5, np.radians(20))  # floor, a side wall, the far wall, the box
    view = _view(T_w, 0)
    samples = surface_samples(view)
    whole_view = conditioning(samples.points, samples.normals)
    threshold = whole_view / 3
    # a hull around the whole image: well conditioned → the hull's points are taken
    whole = np.array([[0, 0], [175, 0], [175, 143], [0, 143]], float)
    _, used = source_points(samples, whole, 1500, 0.15, threshold)
    assert used
    # a small patch of floor: too small a share of the view → all points instead
    patch = np.array([[80, 130], [95, 130], [95, 140], [80, 140]], float)
    points, used = source_points(samples, patch, 1500, 0.15, threshold)
    assert not used and len(points) > 1000
    # the lower half of the image (mostly floor): large enough, but one plane leaves three
    # motions free → all points instead
    lower = np.array([[0, 110], [175, 110], [175, 143], [0, 143]], float)
    inside = samples.pixels[:, 1] >= 110
    assert inside.sum() >= 0.15 * len(samples.points)
    assert conditioning(samples.points[inside], samples.normals[inside]) < threshold
    _, used = source_points(samples, lower, 1500, 0.15, threshold)
    assert not used


def _window_search_system(source, T, target, max_window, max_distance_m, huber_m):
    """Reference for the compiled association: every cell of each point's whole search window
    (the kernel's window rule) is examined, nearest valid sample within ``max_distance_m`` wins;
    returns (H, g, matched) of the point-to-plane system."""
    fx, fy, cx, cy = target.projection[:4]
    s, first = target.step_px, target.first_px
    rows, cols = target.grid_ok.shape
    H, g, matched = np.zeros((6, 6)), np.zeros(6), 0
    for q in source @ T[:3, :3].T + T[:3, 3]:
        if q[2] <= 1e-6:
            continue
        ci = int(np.floor((fx * q[0] / q[2] + cx - first) / s + 0.5))
        ri = int(np.floor((fy * q[1] / q[2] + cy - first) / s + 0.5))
        near = q[2] - max_distance_m
        w = max_window if near <= 1e-6 else min(max_window, int(np.ceil(max(fx, fy) * max_distance_m / near / s)))
        r0, r1, c0, c1 = max(0, ri - w), min(rows, ri + w + 1), max(0, ci - w), min(cols, ci + w + 1)
        if r0 >= r1 or c0 >= c1:
            continue
        ok = target.grid_ok[r0:r1, c0:c1]
        d2 = np.where(ok, np.sum((target.grid_points[r0:r1, c0:c1] - q) ** 2, axis=2), np.inf)
        k = np.unravel_index(np.argmin(d2), d2.shape)
        if d2[k] >= max_distance_m**2:
            continue
        p, n = target.grid_points[r0 + k[0], c0 + k[1]], target.grid_normals[r0 + k[0], c0 + k[1]]
        res = float((q - p) @ n)
        wgt = 1.0 if abs(res) <= huber_m else huber_m / abs(res)
        J = np.concatenate([np.cross(q, n), n])
        H += wgt * np.outer(J, J)
        g += wgt * J * res
        matched += 1
    return H, g, matched


@pytest.mark.parametrize("distortion", [0.0, 0.6])
def test_ring_ordered_association_equals_the_whole_window_search(distortion):
    """The compiled association visits the cells around a point's projection ring by ring and
    stops once no farther ring can hold a nearer sample; it must find what examining the whole
    window finds, also when the target's points do not follow the fitted pinhole (radial
    distortion of the point image, here ~6 px at the corners; the SR4000's XYZ leave ~12 px): the
    stop bound is widened by the fit's largest residual (without that widening this distortion
    changes H by ~4e-5 relative)."""
    from navaid_plugins.vro_ficp.projective import point_to_plane_system

    T_w_ref = camera_pose(0.0, 0.3, 0.8, 0.1, np.radians(20))
    T_w_cur = camera_pose(0.08, 0.32, 0.81, 0.13, np.radians(21))
    points = render_points(T_w_ref).astype(np.float64)
    x, y = points[..., 0] / points[..., 2], points[..., 1] / points[..., 2]
    factor = 1 + distortion * (x * x + y * y)  # the rays bent outwards, ranges kept
    bent = np.stack([x * factor, y * factor, np.ones_like(x)], axis=2)
    bent *= (np.linalg.norm(points, axis=2) / np.linalg.norm(bent, axis=2))[..., None]
    frame = Frame(index=0, timestamp=0.0, intrinsics=INTR, amplitude=np.full(x.shape, 1000.0, np.float32),
                  points=bent.astype(np.float32), confidence=np.ones(x.shape, np.float32))
    target = surface_samples(build_view(frame, ViewSettings(range_sigma_px=0.0)))
    assert (target.projection[4] > 3) == (distortion > 0)  # the fit's largest residual (px)
    source, _ = source_points(surface_samples(_view(T_w_cur, 1)), None, 1500, 0.15, 1e-2)
    T = np.linalg.inv(T_w_ref) @ T_w_cur @ make_pose(so3_exp(np.radians([0.5, -0.5, 0.3])), [0.01, -0.01, 0.01])
    H, g, matched, _, _ = point_to_plane_system(
        np.ascontiguousarray(source), T, target.grid_points, target.grid_normals, target.grid_ok, target.projection,
        float(target.first_px), float(target.step_px), 8, 0.05, 0.01,
    )
    H_ref, g_ref, matched_ref = _window_search_system(source, T, target, 8, 0.05, 0.01)
    assert matched == matched_ref > 0.8 * len(source)
    np.testing.assert_allclose(H, H_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(g, g_ref, rtol=1e-9, atol=1e-12)
