"""The CRC pose graph (paper §IV.B) in GTSAM: Pose3 nodes x_i, BetweenFactorPose3 edges with Ω.

Online, every new node and its edges go to iSAM2 (Kaess et al. 2012), whose incremental update
touches only the part of the Bayes tree the new factors reach: with edges only to recent nodes
the per-frame cost stays bounded as the graph grows. At the end of a run
:meth:`PoseGraph.optimize_batch` minimises F(x) = Σ e_ijᵀ Ω_ij e_ij over the whole graph with
Levenberg–Marquardt, starting from iSAM2's estimate, as the paper solves it.

Node i is frame i; x_0 is held at its initial pose by a tight prior (the graph has a gauge
freedom otherwise). Edge noise is diagonal (Ω is the inverse of a diagonal matrix of variances);
edges may be wrapped in a Huber kernel so that one bad non-consecutive edge cannot bend the graph.
"""

from __future__ import annotations

import gtsam
import numpy as np

__all__ = ["PoseGraph"]


def _key(i: int) -> int:
    return gtsam.symbol("x", i)


class PoseGraph:
    """Pose graph of T_odom_camera nodes with iSAM2 online and LM in batch."""

    def __init__(self, relinearize_threshold: float = 0.01, relinearize_skip: int = 10, huber_k: float = 1.345):
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(relinearize_threshold)
        params.relinearizeSkip = relinearize_skip
        self._isam = gtsam.ISAM2(params)
        self._graph = gtsam.NonlinearFactorGraph()
        self._new_factors = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._huber_k = huber_k
        self.nodes: list[int] = []
        self.edges = 0

    def add_node(self, i: int, initial: np.ndarray, prior_sigma: float | None = None) -> None:
        """Add node x_i at ``initial`` (4×4); a prior with ``prior_sigma`` (rad and m) anchors it."""
        pose = gtsam.Pose3(np.asarray(initial, dtype=np.float64))
        self._new_values.insert(_key(i), pose)
        self.nodes.append(i)
        if prior_sigma is not None:
            noise = gtsam.noiseModel.Isotropic.Sigma(6, prior_sigma)
            factor = gtsam.PriorFactorPose3(_key(i), pose, noise)
            self._new_factors.add(factor)
            self._graph.add(factor)

    def add_edge(self, i: int, j: int, T_i_j: np.ndarray, sigmas: np.ndarray, robust: bool = False) -> None:
        """Edge E_ij: measurement z_ij = T_i_j (maps j into i), Ω_ij = diag(sigmas)⁻²,
        sigmas = (rotation rad ×3, translation m ×3)."""
        noise = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, dtype=np.float64))
        if robust:
            noise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(self._huber_k), noise)
        factor = gtsam.BetweenFactorPose3(_key(i), _key(j), gtsam.Pose3(np.asarray(T_i_j, dtype=np.float64)), noise)
        self._new_factors.add(factor)
        self._graph.add(factor)
        self.edges += 1

    def update(self) -> None:
        """Hand the nodes and edges added since the last call to iSAM2 (one incremental step)."""
        self._isam.update(self._new_factors, self._new_values)
        self._new_factors = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()

    def estimate(self, i: int) -> np.ndarray:
        """iSAM2's current estimate of node x_i (4×4)."""
        return self._isam.calculateEstimatePose3(_key(i)).matrix()

    def optimize_batch(self, max_iterations: int = 100) -> dict[int, np.ndarray]:
        """Levenberg–Marquardt over the whole graph from iSAM2's estimate: {i: T_odom_camera}."""
        if self._new_factors.size() or self._new_values.size():
            self.update()
        start = self._isam.calculateEstimate()
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(max_iterations)
        result = gtsam.LevenbergMarquardtOptimizer(self._graph, start, params).optimize()
        return {i: result.atPose3(_key(i)).matrix() for i in self.nodes}

    def error(self, values: dict[int, np.ndarray]) -> float:
        """F(x) = ½ Σ e_ijᵀ Ω_ij e_ij (GTSAM's convention) at the poses ``values`` {i: 4×4}."""
        v = gtsam.Values()
        for i, T in values.items():
            v.insert(_key(i), gtsam.Pose3(T))
        return float(self._graph.error(v))
