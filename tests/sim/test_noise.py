"""Noise models: the Kinect's depth error and quantisation grow with z², its holes fall in the
projector's shadow and on dark surfaces; the SR4000's ranges wrap at 5 m; noise off is exact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navaid_plugins.sim import SimConfig, SimSensor
from navaid_plugins.sim.render import render
from navaid_plugins.sim.trajectory import Head

WALL_AND_PILLAR = """
name: wall-and-pillar
start: [0.0, 0.0, 0]
items:
  - {type: room, bounds: [-1, -4, 3.5, 4], height: 2.7, material: poster, floor: tiles}
  - {type: pillar, center: [1.5, 0.0], size: [0.3, 0.3], height: 2.7}
"""


def camera(x: float, y: float, height: float = 1.2, pitch_deg: float = 0.0) -> np.ndarray:
    return Head(height, math.radians(pitch_deg), 0.0).pose(x, y, 0.0, 0.0, False)


@pytest.fixture(scope="module")
def wall_sensor(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "wall.yaml"
    path.write_text(WALL_AND_PILLAR)
    return SimSensor(SimConfig(scene=str(path), seed=0))


def test_depth_error_and_step_grow_with_z_squared(wall_sensor):
    stats = {}
    for dist in (1.0, 3.0):
        errs, values = [], []
        for k in range(4):
            f = wall_sensor.view(camera(3.5 - dist, 2.5), index=k)
            win = (slice(200, 280), slice(280, 360))  # the wall straight ahead
            d, c = f.depth[win], f.truth["depth_clean"][win]
            ok = d > 0
            errs.append((d - c)[ok])
            values.append(np.unique(d[ok]))
        e = np.concatenate(errs)
        v = np.unique(np.concatenate(values))
        near = v[np.abs(v - dist) < 0.1]
        stats[dist] = (e.std(), np.median(np.diff(near)))
    (s1, q1), (s3, q3) = stats[1.0], stats[3.0]
    assert 0.0005 < s1 < 0.004 and 0.006 < s3 < 0.03  # σ_z ≈ 1.4 mm · z²
    assert 5 < s3 / s1 < 14
    # quantisation: depth levels z²/(f·b)/8 apart (3.2 mm at 1 m, 2.9 cm at 3 m)
    assert q1 == pytest.approx(1 / (525 * 0.075) / 8, rel=0.15)
    assert q3 == pytest.approx(9 / (525 * 0.075) / 8, rel=0.15)


def test_projector_shadow_left_of_a_foreground_object(wall_sensor):
    f = wall_sensor.view(camera(0.0, 0.0), index=0)
    clean, depth = f.truth["depth_clean"], f.depth
    row = 240
    pillar = np.nonzero(np.abs(clean[row] - 1.35) < 0.2)[0]
    left, right = pillar.min(), pillar.max()
    # shadow width f·b·(1/z_fg − 1/z_bg) px on the wall left of the pillar: (1.35 m, 3.5 m) → 18 px
    width = 525 * 0.075 * (1 / 1.35 - 1 / 3.5)
    band = depth[row - 20 : row + 20, left - int(width) + 2 : left - 1]
    assert (band == 0).mean() > 0.95
    beyond = depth[row - 20 : row + 20, right + 3 : right + 20]
    assert (beyond > 0).mean() > 0.8, "no shadow on the right side"


def test_dark_surfaces_are_holes():
    sensor = SimSensor(SimConfig(scene="office", seed=1))
    geom = None
    dark_seen = 0
    for x in np.linspace(1.5, 6.0, 8):
        for desk_y in (3.0, 4.5):
            # look at the desks' monitors (they face +y) from behind the chairs
            T = Head(1.2, math.radians(10), 0.0).pose(x, desk_y + 1.2, -math.pi / 2, 0.0, False)
            f = sensor.view(T)
            geom = sensor._geom
            r = render(geom, T, f.intrinsics)
            mats = np.asarray(geom.materials)[geom.material[np.maximum(r.face, 0)]]
            dark = (mats == "dark") & (r.face >= 0) & (r.depth > 0.6) & (r.depth < 4.0)
            if dark.sum() > 200:
                dark_seen += 1
                assert (f.depth[dark] == 0).mean() > 0.5
                other = (mats == "plaster") & (r.depth > 0.6) & (r.depth < 3.0) & (r.cos_incidence > 0.5)
                if other.sum() > 200:
                    assert (f.depth[other] > 0).mean() > 0.9
    assert dark_seen >= 1


def test_tof_ranges_wrap_at_five_metres():
    wrapped = SimSensor(SimConfig(scene="corridor", mode="tof", seed=2, pitch_deg=5))
    plain = SimSensor(SimConfig(scene="corridor", mode="tof", seed=2, pitch_deg=5, tof_wrap=False))
    fw, fp = wrapped.frame_at(0), plain.frame_at(0)
    ray_norm = np.linalg.norm(fw.points, axis=-1) / np.maximum(fw.depth, 1e-9)
    clean_range = fw.truth["depth_clean"] * ray_norm
    far = (clean_range > 5.5) & (clean_range < 9.0) & (fw.confidence > 0.2)
    assert far.sum() > 50
    rw = np.linalg.norm(fw.points, axis=-1)[far]
    rp = np.linalg.norm(fp.points, axis=-1)[far]
    assert np.median(np.abs(rw - (clean_range[far] - 5.0))) < 0.1
    assert np.median(np.abs(rp - clean_range[far])) < 0.1
    # the far pixels are dim: confidence falls with the amplitude
    near = (clean_range < 4.0) & (fw.confidence > 0)
    assert np.median(fw.amplitude[near]) > 1.5 * np.median(fw.amplitude[far])
    assert np.median(fw.confidence[near]) > np.median(fw.confidence[far])


def test_noise_off_is_exact():
    sensor = SimSensor(SimConfig(scene="office", seed=0, noise=False))
    f = sensor.frame_at(5)
    clean = f.truth["depth_clean"]
    inside = (clean >= 0.5) & (clean <= 4.5)
    assert np.array_equal(f.depth[inside], clean[inside]) and (f.depth[~inside] == 0).all()
    tof = SimSensor(SimConfig(scene="office", seed=0, noise=False, mode="tof", tof_wrap=False)).frame_at(5)
    ok = tof.confidence > 0
    assert np.abs(tof.depth[ok] - tof.truth["depth_clean"][ok]).max() < 1e-4


def test_glass_gives_no_depth_but_colour():
    sensor = SimSensor(SimConfig(scene="office", seed=2))
    pane = next(it for it in sensor.scene.items if it.name == "window").boxes[0]
    T = Head(1.5, 0.0, 0.0).pose(2.5, pane.center[1], math.pi, 0.0, False)
    f = sensor.view(T)
    r = render(sensor._geom, T, f.intrinsics)
    mats = np.asarray(sensor._geom.materials)[sensor._geom.material[np.maximum(r.face, 0)]]
    glass = (mats == "glass") & (r.face >= 0)
    assert glass.sum() > 5000
    assert (f.depth[glass] == 0).all()
    assert f.color[glass].mean() > 60
    assert f.truth["depth_clean"][glass].min() > 2.0  # the truth still knows where the pane is
