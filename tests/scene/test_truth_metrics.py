"""The ``truth-metrics`` output: its exact (shapely) IoU and unsafe fraction agree with the numpy
scanline metric of navaid.metrics.polygon, and a sim run reports every metric."""

from __future__ import annotations

import numpy as np
import pytest

from navaid.metrics.polygon import polygon_iou, unsafe_area
from navaid_plugins.truth_metrics import iou_and_unsafe_fraction

sim = pytest.importorskip("navaid_plugins.sim", reason="the sim sensor")


def _star(rng: np.random.Generator, n: int, center: np.ndarray) -> np.ndarray:
    """A star-shaped polygon (n, 2) about ``center``, radii 1–5 m (like a free-space polygon)."""
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(1.0, 5.0, n)
    return center + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)


@pytest.mark.parametrize("seed", range(5))
def test_exact_metrics_match_scanlines(seed):
    rng = np.random.default_rng(seed)
    pred, truth = _star(rng, 40, np.zeros(2)), _star(rng, 300, rng.normal(0, 0.5, 2))
    iou, unsafe = iou_and_unsafe_fraction(pred, truth)
    # the scanline metric's error bound at 20000 rows is far below 1e-3 for these sizes
    assert iou == pytest.approx(polygon_iou(pred, truth, 20000), abs=1e-3)
    assert unsafe == pytest.approx(unsafe_area(pred, truth, 20000)[1], abs=1e-3)


def test_self_touching_prediction_is_repaired():
    """A bow-tie (two triangles touching at a point) is scored by its two triangles."""
    bowtie = np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]])
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    iou, unsafe = iou_and_unsafe_fraction(bowtie, square)
    assert iou == pytest.approx(0.5) and unsafe == pytest.approx(0.0)


def test_sim_run_reports_metrics(navaid_run, tmp_path):
    profile = {
        "name": "truth-metrics-test",
        "sensor": {"plugin": "sim", "scene": "office", "frames": 4},
        "scene": [{"plugin": "manhattan-floor"}, {"plugin": "free-space", "sensed_depth_m": 4.5}],
        "outputs": [{"plugin": "truth-metrics"}],
    }
    result = navaid_run(profile, out_dir=tmp_path / "run")
    assert result.exit_code == 0 and not result.report.get("errors")
    m = result.report["plugins"]["truth-metrics"]["metrics"]
    assert m["frames_scored"] == 4
    assert m["iou_median"] >= 0.9 and m["unsafe_p99"] <= 0.01
    assert m["floor_err_deg_max"] <= 2.0 and m["manhattan_err_deg_max"] <= 2.0
    assert {"ground", "wall", "table"} <= set(m["classes_in_view"])
    assert m["clearance_min_m"] > 0.2
