"""Training vectors and ground truth from labelled sim frames (:mod:`.scenes`).

The ground truth of a segmented patch is the majority class of its pixels' labels (pixels of no
class count as a class of their own: a patch mostly of unlabelled pixels, e.g. the ceiling or a
door leaf, has none). The O_k-GMM trains on the HLF-k vectors (or BF vectors for ground and wall)
of the patches whose ground truth is O_k, at least ``MIN_PURITY`` of whose pixels are of O_k and
that are large enough to be classified (``MIN_CLASSIFIED_AREA_M2``): clean examples (our choice).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .gmm import CLASS_HLF, CLASSES
from .recognizer import MIN_CLASSIFIED_AREA_M2, Analysis, analyse

__all__ = ["patch_truth", "TrainingSet", "NO_CLASS"]

NO_CLASS = 255
#: training patches are at least this pure (share of their pixels of their majority class).
MIN_PURITY = 0.8


def patch_truth(analysis: Analysis, class_labels: np.ndarray, with_purity: bool = False):
    """The majority class of each patch's pixels (``class_labels`` H×W uint8 index into
    :data:`CLASSES`, 255 = none, at the frame's resolution); with ``with_purity`` a list of
    (class, share of the patch's pixels of that class)."""
    step = analysis.cloud.step
    grid = class_labels[::step, ::step].reshape(-1)
    out = []
    for p in analysis.patches:
        counts = np.bincount(grid[p.pixels], minlength=256)
        k = int(np.argmax(counts))
        cls = CLASSES[k] if k < len(CLASSES) else None
        out.append((cls, counts[k] / p.pixels.size) if with_purity else cls)
    return out


@dataclass
class TrainingSet:
    """Feature vectors per class, gathered frame by frame (see the module docstring)."""

    vectors: dict[str, list[np.ndarray]] = field(default_factory=lambda: {c: [] for c in CLASSES})
    frames: int = 0

    def add(self, labelled) -> None:
        """Add the vectors of one :class:`~.scenes.LabelledFrame`."""
        a = analyse(labelled.frame)
        for p, vecs, (truth, purity) in zip(a.patches, a.hlf.vectors, patch_truth(a, labelled.class_labels, True)):
            if truth is None or purity < MIN_PURITY or p.A < MIN_CLASSIFIED_AREA_M2:
                continue
            t = CLASS_HLF[truth]
            x = p.bf if t == 0 else vecs.get(t)
            if x is not None:
                self.vectors[truth].append(x)
        self.frames += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {c: np.array(v) for c, v in self.vectors.items()}
