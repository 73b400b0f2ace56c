"""The GMM Plane Classifier (GMM-PC, Ye et al. 2016 §V-C): 8 Gaussian mixtures O_k-GMM, one per
object type O_1 … O_8 = doorway, hallway, stairway, parallelepiped, monitor, table, ground, wall.

p(x|λ) = Σ_i ω_i g(x | μ_i, Σ_i) (Eq. 3) over D-dimensional feature vectors x (D = 3, 4 or 5):
the O_k-GMM of a complex object reads the HLF vectors of its HLF (doorway HLF-1, hallway HLF-2,
stairway HLF-3, parallelepiped HLF-4, monitor HLF-5, table HLF-6); the ground- and wall-GMMs
read the BF vectors [O, A, H]. λ is fitted by EM (scikit-learn, full covariances). The number of
components M is chosen as the paper does: train with I = 1, 2, … components and stop at the
first I where the mean |p_I(x) − p_{I+1}(x)| over the training vectors, relative to the mean
p_I(x) (so that the threshold is unitless: our choice), falls below ``threshold``.
p_min^k is the smallest density of the trained O_k-GMM over its training vectors (the paper) once
the ``outlier_share`` least likely of them (default 2 %) are set aside as outliers: a patch's
ground truth is the majority label of its pixels, so a few training vectors are of patches that
merely overlap an O_k object, and the very smallest density would let a complex GMM accept almost
any vector with its HLF (our choice). A patch is an O_k-plane when p_k(x|λ) > p_min^k. A complex classification overrides an elementary one; among
several complex (or elementary) classes the one whose log p_k(x) − log p_min^k is largest wins
(the paper does not say; our choice). The wall GMM reads A and H, the ground GMM A and the
table GMM A, capped at the 90th percentile of their training vectors (``caps``, applied when the
density is evaluated, for p_min too; the GMM is fitted on the vectors as they are; our choice): a
plane larger or taller than most training walls (a whole wall seen from the head, 6–8 m² and
2.5 m high) is no less a wall, nor is a top larger than most training tops (the issue's tops
reach 1.8 × 1.8 m, but 90 % of the training tops show less than 1.21 m², so a 2.2 m² top lay
in the table GMM's thin A tail) less a table top; a ground's height is not capped (a table top is not
the ground), nor are the table's height and distance d, and the other complex GMMs keep their
features uncapped (a box face's size is what tells it from a wall). Densities are evaluated with numpy (scikit-learn
is only needed for training).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CLASSES", "CLASS_HLF", "COMPLEX", "ObjectGMM", "train_object_gmm", "PlaneClassifier", "PlaneLabel"]

CLASSES = ("doorway", "hallway", "stairway", "parallelepiped", "monitor", "table", "ground", "wall")
#: the HLF whose vectors each O_k-GMM reads (0 = the BF vector of an elementary plane).
CLASS_HLF = {"doorway": 1, "hallway": 2, "stairway": 3, "parallelepiped": 4, "monitor": 5, "table": 6, "ground": 0, "wall": 0}
COMPLEX = CLASSES[:6]
QUANTILES = 101
#: the feature dimensions capped (A = 1, H = 2: ground its area, wall both, table its HLF-6 A), and
#: the training quantile of the caps.
CAPPED_DIMS = {"ground": (1,), "wall": (1, 2), "table": (1,)}
CAP_QUANTILE = 0.9


@dataclass
class ObjectGMM:
    """One trained O_k-GMM: ``weights`` ω (M,), ``means`` μ (M, D), ``covariances`` Σ (M, D, D);
    ``log_p_min`` = log p_min^k; ``log_p_quantiles`` the 0–100 % quantiles of log p over the
    training vectors (for a confidence in [0, 1]); ``n_train`` training vectors; ``caps`` (D,)
    upper bounds the features are clipped to before the density (inf = none)."""

    cls: str
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    log_p_min: float
    log_p_quantiles: np.ndarray
    n_train: int
    caps: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.weights = np.asarray(self.weights, float)
        self.means = np.asarray(self.means, float)
        d = self.means.shape[1]
        self.caps = np.full(d, np.inf) if self.caps is None else np.asarray(self.caps, float)
        self.covariances = np.asarray(self.covariances, float)
        self.log_p_quantiles = np.asarray(self.log_p_quantiles, float)
        chol = np.linalg.cholesky(self.covariances)
        self._inv_chol = np.linalg.inv(chol)
        self._log_norm = (np.log(self.weights) - 0.5 * d * math.log(2 * math.pi)
                          - np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1))

    @property
    def M(self) -> int:
        return len(self.weights)

    @property
    def D(self) -> int:
        return self.means.shape[1]

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """log p(x|λ) of vectors x (n, D) (or one (D,) → scalar array)."""
        x = np.minimum(np.atleast_2d(np.asarray(x, float)), self.caps)
        diff = x[:, None, :] - self.means[None]
        y = np.einsum("mij,nmj->nmi", self._inv_chol, diff)
        logs = self._log_norm[None] - 0.5 * (y * y).sum(axis=-1)
        top = logs.max(axis=1, keepdims=True)
        return (top + np.log(np.exp(logs - top).sum(axis=1, keepdims=True)))[:, 0]

    def confidence(self, log_p: float) -> float:
        """Fraction of the training vectors with a lower density (0–1)."""
        return float(np.searchsorted(self.log_p_quantiles, log_p) / len(self.log_p_quantiles))

    def to_json(self) -> dict:
        return {
            "cls": self.cls, "weights": self.weights.tolist(), "means": self.means.tolist(),
            "covariances": self.covariances.tolist(), "log_p_min": self.log_p_min,
            "log_p_quantiles": self.log_p_quantiles.tolist(), "n_train": self.n_train,
            "caps": [None if np.isinf(c) else float(c) for c in self.caps],
        }

    @classmethod
    def from_json(cls, d: dict) -> ObjectGMM:
        caps = d.get("caps")
        caps = None if caps is None else [np.inf if c is None else c for c in caps]
        return cls(d["cls"], d["weights"], d["means"], d["covariances"], d["log_p_min"], d["log_p_quantiles"], d["n_train"], caps)


#: default variance added to the diagonal of every covariance (sklearn's ``reg_covar``): a floor
#: of 0.03 (rad, m², m) standard deviation, the measurement noise of real frames (a wall's
#: orientation from an estimated up direction is a degree or two off vertical, where the sim's are
#: within 0.2°).
REG_COVAR = 1e-3


def _fit(x: np.ndarray, m: int, seed: int, reg_covar: float):
    from sklearn.mixture import GaussianMixture

    return GaussianMixture(m, covariance_type="full", reg_covar=reg_covar, n_init=2, random_state=seed).fit(x)


def train_object_gmm(
    cls: str, x: np.ndarray, threshold: float = 0.1, max_components: int = 8, seed: int = 0, outlier_share: float = 0.02,
    reg_covar: float = REG_COVAR,
) -> ObjectGMM:
    """Train the O_k-GMM of class ``cls`` on its vectors ``x`` (n, D), choosing M and p_min^k as
    in the module docstring (M at most ``max_components`` and at most n/10; ``reg_covar`` added
    to the covariances' diagonals; the features of :data:`CAPPED_DIMS` capped, see the module
    docstring)."""
    x = np.asarray(x, float)
    caps = np.full(x.shape[1], np.inf)
    for k in CAPPED_DIMS.get(cls, ()):
        caps[k] = float(np.quantile(x[:, k], CAP_QUANTILE))
    if len(x) < x.shape[1] + 1:
        raise ValueError(f"{cls}: {len(x)} training vectors are too few for a {x.shape[1]}-D GMM")
    limit = max(1, min(max_components, len(x) // 10))
    current = _fit(x, 1, seed, reg_covar)
    for m in range(1, limit):
        nxt = _fit(x, m + 1, seed, reg_covar)
        p, q = np.exp(current.score_samples(x)), np.exp(nxt.score_samples(x))
        if np.mean(np.abs(p - q)) < threshold * np.mean(p):
            break
        current = nxt
    g = ObjectGMM(cls, current.weights_, current.means_, current.covariances_, 0.0, np.zeros(QUANTILES), len(x), caps)
    logs = g.log_density(x)
    g.log_p_min = float(np.sort(logs)[int(np.floor(outlier_share * len(logs)))])
    g.log_p_quantiles = np.quantile(logs, np.linspace(0, 1, QUANTILES))
    return g


@dataclass
class PlaneLabel:
    """A patch's class (None = unclassified), the HLF it was classified by (0 = BF), log p_k and
    the confidence in [0, 1]."""

    cls: str | None
    hlf: int = 0
    log_p: float = -math.inf
    confidence: float = 0.0


class PlaneClassifier:
    """The GMM-PC: the 8 O_k-GMMs (see the module docstring)."""

    def __init__(self, gmms: dict[str, ObjectGMM]):
        missing = [c for c in CLASSES if c not in gmms]
        if missing:
            raise ValueError(f"the model lacks the GMMs of {', '.join(missing)}")
        self.gmms = gmms

    def classify(self, bf: np.ndarray, hlf_vectors: dict[int, np.ndarray]) -> PlaneLabel:
        """The label of one patch from its BF vector and its HLF vectors {t: x}."""
        for group in (COMPLEX, ("ground", "wall")):
            best = None
            for cls in group:
                t = CLASS_HLF[cls]
                x = bf if t == 0 else hlf_vectors.get(t)
                if x is None:
                    continue
                g = self.gmms[cls]
                lp = float(g.log_density(x)[0])
                if lp > g.log_p_min and (best is None or lp - g.log_p_min > best[0]):
                    best = (lp - g.log_p_min, PlaneLabel(cls, t, lp, g.confidence(lp)))
            if best is not None:
                return best[1]
        return PlaneLabel(None)
