"""Output plugin ``truth-metrics``: scores a run's scene estimates against the simulator's truth.

Per frame, when the frame carries ``truth`` (the ``sim`` sensor) and the state has the estimate:

* ``iou``: free-space polygon IoU: ``free_space.polygon_camera`` taken into the sim's world frame
  through the true camera pose (so odometry drift does not count against the free space), against
  the truth the sensor can observe: ``truth["free_space_sensed_abs"]`` (the visibility region cut
  at the sensor's depth range) when ``sensed: true``, else ``truth["free_space_abs"]`` (10 m);
* ``unsafe_fraction``: the part of the predicted polygon that the truth does not call free;

  both from one exact polygon intersection (shapely/GEOS, ~0.3 ms for the sim's polygons; the
  numpy scanline metric of :mod:`navaid.metrics.polygon` costs ~50 ms per call at 2000 rows, too
  much for a realtime run); a self-touching prediction is repaired with ``make_valid`` first;
* ``floor_err_deg``: angle between the estimated and true floor normals (camera frame);
* ``manhattan_err_deg``: rotation error of ``world_from_camera`` against the true
  ``truth["world_from_camera"]`` (modulo quarter turns about z: which horizontal Manhattan axis is
  called x is a convention);
* ``classes``: the recognised object labels seen in the run, against the true labels in view;
* ``clearance_min_m`` and ``collisions``: the least horizontal distance from the true camera
  position (the user) to any true obstacle footprint or wall, and how many times it fell below
  ``collision_radius_m`` (a touch).

Both poses are compared in the absolute frame, which the sim's world frame is by contract, so only
the rotation matters (the translation of ``world_from_camera`` is the odometry's). The summary
(medians, the 99th percentile of the unsafe fraction, frame counts) goes into report.json under
``metrics``, which ``navaid regress`` compares with golden values.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from navaid import Output, PluginConfig, hookimpl
import shapely
from navaid.geometry import points_in_polygon
from navaid.metrics.polygon import manhattan_error_deg, plane_normal_error_deg, polygon_camera_to_world

__all__ = ["TruthMetrics"]


class TruthMetricsConfig(PluginConfig):
    sensed: bool = Field(True, description="score free space against the truth within the sensor's depth range (true) or to 10 m (false)")
    collision_radius_m: float = Field(0.2, gt=0, le=2, description="the user touches an obstacle or wall closer than this (m, 0-2]")
    min_visible_fraction: float = Field(
        0.001, ge=0, le=1, description="a true label counts as in view when it covers at least this fraction of the image (0-1)"
    )


class TruthMetrics(Output):
    """Free-space IoU, unsafe area, floor and Manhattan errors and object classes against sim truth."""

    name = "truth-metrics"
    Config = TruthMetricsConfig
    needs = ("truth",)
    uses = ("free_space", "floor", "world_from_camera", "objects")

    def open(self) -> None:
        self.values: dict[str, list[float]] = {k: [] for k in ("iou", "unsafe_fraction", "floor_err_deg", "manhattan_err_deg")}
        self.classes_seen: set[str] = set()
        self.classes_true: set[str] = set()
        self.frames = 0
        self.clearance_min = np.inf
        self.collisions = 0
        self._touching = False
        # the inside test's library loads now, not on the first frame
        points_in_polygon(np.zeros((1, 2)), np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]))

    def emit(self, state) -> None:
        truth = state.frame.truth or {}
        self.frames += 1
        true_poly = truth.get("free_space_sensed_abs" if self.config.sensed else "free_space_abs")
        if true_poly is None:
            true_poly = truth.get("free_space_abs")
        T_world_camera = truth.get("world_from_camera")
        if state.free_space is not None and true_poly is not None and len(true_poly) >= 3 and T_world_camera is not None:
            pred = polygon_camera_to_world(state.free_space.polygon_camera, T_world_camera)
            if len(pred) >= 3:
                iou, unsafe = iou_and_unsafe_fraction(pred, np.asarray(true_poly, float))
                self.values["iou"].append(iou)
                self.values["unsafe_fraction"].append(unsafe)
            else:
                self.values["iou"].append(0.0)
        if state.floor is not None and truth.get("floor_plane_camera") is not None:
            self.values["floor_err_deg"].append(plane_normal_error_deg(state.floor.plane_camera, truth["floor_plane_camera"]))
        if state.world_from_camera is not None and truth.get("world_from_camera") is not None:
            R_est = np.asarray(state.world_from_camera)[:3, :3]
            R_true = np.asarray(truth["world_from_camera"])[:3, :3]
            self.values["manhattan_err_deg"].append(manhattan_error_deg(R_est, R_true, symmetry="yaw"))
        gt = state.frame.ground_truth_pose
        if gt is not None and (truth.get("obstacles") or truth.get("walls")):
            d = _clearance(np.asarray(gt, float)[:2, 3], truth)
            self.clearance_min = min(self.clearance_min, d)
            touching = d < self.config.collision_radius_m
            self.collisions += int(touching and not self._touching)
            self._touching = touching
        for obj in state.objects or []:
            self.classes_seen.add(obj.label)
        labels, names = truth.get("labels"), truth.get("label_names")
        if labels is not None and names:
            labels = np.asarray(labels)
            counts = np.bincount(labels.ravel().astype(np.intp, copy=False))
            for i in np.flatnonzero(counts >= self.config.min_visible_fraction * labels.size).tolist():
                name = names.get(i) or names.get(str(i))
                if i and name:
                    self.classes_true.add(name)

    def finish(self) -> dict:
        metrics: dict[str, object] = {"frames_scored": self.frames}
        for key, values in self.values.items():
            if not values:
                continue
            a = np.asarray(values, dtype=np.float64)
            if key == "unsafe_fraction":
                metrics["unsafe_p99"] = float(np.percentile(a, 99))
            else:
                metrics[f"{key}_median"] = float(np.median(a))
                metrics[f"{key}_max" if key != "iou" else "iou_min"] = float(a.max() if key != "iou" else a.min())
        if np.isfinite(self.clearance_min):
            metrics["clearance_min_m"] = float(self.clearance_min)
            metrics["collisions"] = self.collisions
        if self.classes_seen or self.classes_true:
            metrics["classes_recognised"] = sorted(self.classes_seen)
            metrics["classes_in_view"] = sorted(self.classes_true)
        return {"metrics": metrics}


def _polygonal(points: np.ndarray) -> shapely.Geometry:
    """The (N, 2) ring as a valid shapely geometry (its polygonal part when it self-touches; empty
    for fewer than 3 vertices)."""
    if len(points) < 3:
        return shapely.Polygon()
    shape = shapely.Polygon(points)
    if shape.is_valid:
        return shape
    parts = shapely.get_parts(shapely.make_valid(shape))
    return shapely.union_all([p for p in parts if p.geom_type in ("Polygon", "MultiPolygon")])


def iou_and_unsafe_fraction(pred: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(IoU, unsafe fraction) of the predicted free polygon ``pred`` (N, 2) against the true one
    ``truth`` (M, 2), both in the world frame (m): the unsafe fraction is the predicted area
    outside the truth over the predicted area (0 for an empty prediction)."""
    a, b = _polygonal(pred), _polygonal(truth)
    inter = shapely.area(shapely.intersection(a, b))
    area_a, area_b = a.area, b.area
    union = area_a + area_b - inter
    iou = float(inter / union) if union > 0 else 0.0
    unsafe = float(max(area_a - inter, 0.0) / area_a) if area_a > 0 else 0.0
    return iou, unsafe


def _clearance(p: np.ndarray, truth: dict) -> float:
    """Least distance (m) from the point p (x, y) to the true obstacle footprints (0 inside one)
    and walls (all segments at once)."""
    starts, ends = [], []
    for obs in truth.get("obstacles") or []:
        fp = np.asarray(obs["footprint_abs"], float).reshape(-1, 2)
        if len(fp) >= 3 and points_in_polygon(p[None], fp)[0]:
            return 0.0
        starts.append(fp)
        ends.append(np.roll(fp, -1, axis=0))
    for wall in truth.get("walls") or []:
        w = np.asarray(wall, float).reshape(2, 2)
        starts.append(w[:1])
        ends.append(w[1:])
    if not starts:
        return float("inf")
    a, b = np.concatenate(starts), np.concatenate(ends)
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return float(np.min(np.linalg.norm(p - (a + s[:, None] * ab), axis=1)))


@hookimpl
def navaid_register_plugins(register):
    register(TruthMetrics)
