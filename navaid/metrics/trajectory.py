"""Trajectory metrics as the TUM RGB-D benchmark tools define them, plus FPE.

* Association: ``associate.py``: candidate pairs with |t_est − t_gt| < 20 ms, taken greedily by
  increasing time difference, each stamp used once.
* ATE: ``evaluate_ate.py``: RMSE (m) of the position differences after the rigid-body (SE(3), no
  scale) alignment of Umeyama (1991) / Horn of the estimate onto the ground truth.
* RPE: ``evaluate_rpe.py`` with a fixed delta (default 1 s): for every associated estimate pose i,
  the pose j closest to t_i + delta (within 20 ms); E = (P_i⁻¹ P_j)(Q_i⁻¹ Q_j)⁻¹ with Q ground
  truth and P estimate (the script's ominus); RMSE of ‖trans(E)‖ (m) and of angle(E) (deg),
  divided by delta so they read per second.
* FPE: final position error: ‖p_end_est − p_end_gt‖ after aligning the first poses, as a percentage
  of the ground-truth path length (for looped paths, the CRC paper's Table I measure).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "associate",
    "umeyama_alignment",
    "ate",
    "rpe",
    "fpe",
    "TrajectoryMetrics",
    "evaluate",
    "plot_evaluation",
]

Trajectory = tuple[np.ndarray, np.ndarray]  # (stamps (N,), poses (N, 4, 4))


def associate(a: np.ndarray, b: np.ndarray, max_difference: float = 0.02) -> list[tuple[int, int]]:
    """Index pairs (i, j) with |a_i − b_j| < max_difference (s), greedily by smallest difference,
    each index used at most once; sorted by i."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size == 0 or b.size == 0:
        return []
    order = np.argsort(b)
    bs = b[order]
    candidates = []
    for i, t in enumerate(a):
        lo = np.searchsorted(bs, t - max_difference, side="left")
        hi = np.searchsorted(bs, t + max_difference, side="right")
        for k in range(lo, hi):
            d = abs(t - bs[k])
            if d < max_difference:
                candidates.append((d, i, int(order[k])))
    candidates.sort()
    used_a: set[int] = set()
    used_b: set[int] = set()
    pairs = []
    for _, i, j in candidates:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    return sorted(pairs)


def umeyama_alignment(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """4×4 rigid transform T (rotation + translation, no scale) minimising Σ‖target − T·source‖²
    for N×3 point sets (Umeyama 1991)."""
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    mu_s, mu_t = source.mean(0), target.mean(0)
    cov = (target - mu_t).T @ (source - mu_s) / len(source)
    U, _, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1
    R = U @ S @ Vt
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = mu_t - R @ mu_s
    return T


def _rotation_angle(R: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def ate(est: Trajectory, gt: Trajectory, max_difference: float = 0.02) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(ATE RMSE m, per-pose errors m, aligned estimate positions, matched timestamps)."""
    pairs = associate(est[0], gt[0], max_difference)
    if len(pairs) < 3:
        raise ValueError(f"only {len(pairs)} poses of the estimate match the ground truth within {max_difference * 1e3:.0f} ms (need 3)")
    i, j = np.array(pairs).T
    p_est = est[1][i, :3, 3]
    p_gt = gt[1][j, :3, 3]
    T = umeyama_alignment(p_est, p_gt)
    aligned = p_est @ T[:3, :3].T + T[:3, 3]
    errors = np.linalg.norm(aligned - p_gt, axis=1)
    return float(np.sqrt(np.mean(errors**2))), errors, aligned, est[0][i]


def rpe(est: Trajectory, gt: Trajectory, delta: float = 1.0, max_difference: float = 0.02) -> tuple[float, float, int]:
    """(translational RMSE m/s, rotational RMSE deg/s, number of pairs) over pose pairs
    ``delta`` seconds apart."""
    pairs = associate(est[0], gt[0], max_difference)
    if len(pairs) < 2:
        raise ValueError("fewer than 2 poses of the estimate match the ground truth")
    i_idx, j_idx = np.array(pairs).T
    t = est[0][i_idx]
    P = est[1][i_idx]
    Q = gt[1][j_idx]
    trans, rot = [], []
    for a in range(len(t)):
        b = int(np.argmin(np.abs(t - (t[a] + delta))))
        if b <= a or abs(t[b] - (t[a] + delta)) > max_difference:
            continue
        E = (np.linalg.inv(P[a]) @ P[b]) @ np.linalg.inv(np.linalg.inv(Q[a]) @ Q[b])
        trans.append(np.linalg.norm(E[:3, 3]) / delta)
        rot.append(np.degrees(_rotation_angle(E[:3, :3])) / delta)
    if not trans:
        raise ValueError(f"the trajectory is shorter than the RPE delta of {delta} s")
    trans_a, rot_a = np.asarray(trans), np.asarray(rot)
    return float(np.sqrt(np.mean(trans_a**2))), float(np.sqrt(np.mean(rot_a**2))), len(trans)


def fpe(est: Trajectory, gt: Trajectory | None = None, max_difference: float = 0.02) -> float:
    """Final position error in % of the path length.

    With ground truth: both trajectories are expressed relative to their first matched pose and
    the end points compared; the path length is the ground truth's. Without: the path is assumed
    to close a loop (end = start) and the estimate's own length is used.
    """
    if gt is None:
        p = est[1][:, :3, 3]
        length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        if length <= 0:
            raise ValueError("the trajectory does not move")
        return 100.0 * float(np.linalg.norm(p[-1] - p[0])) / length
    pairs = associate(est[0], gt[0], max_difference)
    if len(pairs) < 2:
        raise ValueError("fewer than 2 poses of the estimate match the ground truth")
    (i0, j0), (i1, j1) = pairs[0], pairs[-1]
    rel_est = np.linalg.inv(est[1][i0]) @ est[1][i1]
    rel_gt = np.linalg.inv(gt[1][j0]) @ gt[1][j1]
    p_gt = gt[1][[j for _, j in pairs], :3, 3]
    length = float(np.sum(np.linalg.norm(np.diff(p_gt, axis=0), axis=1)))
    if length <= 0:
        raise ValueError("the ground truth does not move")
    return 100.0 * float(np.linalg.norm(rel_est[:3, 3] - rel_gt[:3, 3])) / length


@dataclass
class TrajectoryMetrics:
    """Results of :func:`evaluate`; None where the trajectory is too short for a metric."""

    matched_poses: int
    ate_rmse_m: float
    rpe_trans_m_s: float | None
    rpe_rot_deg_s: float | None
    rpe_pairs: int
    fpe_percent: float | None
    path_length_m: float
    duration_s: float

    def to_json(self) -> dict:
        return asdict(self)


def evaluate(est: Trajectory, gt: Trajectory, delta: float = 1.0, max_difference: float = 0.02) -> TrajectoryMetrics:
    """ATE, RPE (pairs ``delta`` s apart) and FPE of an estimate against ground truth."""
    rmse, _, _, stamps = ate(est, gt, max_difference)
    try:
        rpe_t, rpe_r, n = rpe(est, gt, delta, max_difference)
    except ValueError:
        rpe_t, rpe_r, n = None, None, 0
    try:
        fpe_value: float | None = fpe(est, gt, max_difference)
    except ValueError:
        fpe_value = None
    pairs = associate(est[0], gt[0], max_difference)
    p_gt = gt[1][[j for _, j in pairs], :3, 3]
    length = float(np.sum(np.linalg.norm(np.diff(p_gt, axis=0), axis=1)))
    return TrajectoryMetrics(
        matched_poses=len(pairs),
        ate_rmse_m=rmse,
        rpe_trans_m_s=rpe_t,
        rpe_rot_deg_s=rpe_r,
        rpe_pairs=n,
        fpe_percent=fpe_value,
        path_length_m=length,
        duration_s=float(stamps[-1] - stamps[0]),
    )


#: the metrics a baseline comparison reports (lower is better for each)
COMPARED = ("ate_rmse_m", "rpe_trans_m_s", "rpe_rot_deg_s", "fpe_percent")


def error_reduction(metrics: TrajectoryMetrics, baseline: TrajectoryMetrics) -> dict[str, float | None]:
    """Per metric of :data:`COMPARED`, how much lower the estimate's error is than the baseline's,
    in % of the baseline's (the CRC paper's Table I: PGO against dead reckoning); negative when
    the estimate is worse, None when either is missing or the baseline's is 0."""
    out: dict[str, float | None] = {}
    for key in COMPARED:
        a, b = getattr(metrics, key), getattr(baseline, key)
        out[key] = None if a is None or b is None or b == 0 else 100.0 * (b - a) / b
    return out


def plot_evaluation(
    est: Trajectory,
    gt: Trajectory,
    metrics: TrajectoryMetrics,
    path: Path,
    baseline: tuple[Trajectory, TrajectoryMetrics] | None = None,
) -> None:
    """PNG: the trajectories seen from the top (the ground truth's plane of largest motion), and
    the ATE error over time; with ``baseline`` (its trajectory and metrics) drawn beside the
    estimate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, errors, aligned, stamps = ate(est, gt)
    p_gt = gt[1][:, :3, 3]
    centre = p_gt.mean(0)
    _, _, Vt = np.linalg.svd(p_gt - centre)
    axes = Vt[:2]  # the plane of largest motion
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    g2 = (p_gt - centre) @ axes.T
    e2 = (aligned - centre) @ axes.T
    ax1.plot(g2[:, 0], g2[:, 1], "k-", label="ground truth")
    ax1.plot(e2[:, 0], e2[:, 1], "C1-", label="estimate (aligned)")
    title = f"top view  ATE {metrics.ate_rmse_m:.3f} m"
    if baseline is not None:
        _, b_errors, b_aligned, b_stamps = ate(baseline[0], gt)
        b2 = (b_aligned - centre) @ axes.T
        ax1.plot(b2[:, 0], b2[:, 1], "C0--", label="baseline (aligned)")
        ax2.plot(b_stamps - stamps[0], b_errors, "C0--", label="baseline")
        title += f" (baseline {baseline[1].ate_rmse_m:.3f} m)"
    ax1.plot(g2[0, 0], g2[0, 1], "ko")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_xlabel("m")
    ax1.set_ylabel("m")
    ax1.set_title(title)
    ax1.legend()
    ax2.plot(stamps - stamps[0], errors, "C3-", label="estimate")
    if baseline is not None:
        ax2.legend()
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("position error (m)")
    rpe_text = f"RPE {metrics.rpe_trans_m_s:.3f} m/s, {metrics.rpe_rot_deg_s:.2f} deg/s" if metrics.rpe_trans_m_s is not None else "RPE n/a"
    ax2.set_title(rpe_text)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
