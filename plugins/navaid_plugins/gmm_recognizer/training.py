"""Training of the GMM-PC on Type I scenes (:mod:`.scenes`): the paper trains each O_k-GMM on the
HLF vectors of O_k-scenes (§V-C, 500 datasets each); here every class's scenes are rendered in the
requested modes from each seed (seed 0 = the training views; other seeds = new views of the same
scenes), and the O_k-GMM trains on the vectors of the patches whose ground truth is O_k, whatever
scene they come from.
"""

from __future__ import annotations

from collections.abc import Iterable

from tqdm import tqdm

from . import scenes
from .dataset import TrainingSet
from .gmm import CLASSES, REG_COVAR, ObjectGMM, train_object_gmm

__all__ = ["collect", "train"]


def collect(seeds: Iterable[int], n_scenes: int, modes: Iterable[str], progress: bool = True) -> TrainingSet:
    """The training vectors of ``n_scenes`` Type I scenes per class, per seed and mode."""
    specs = [s for seed in seeds for mode in modes for cls in CLASSES
             for s in scenes.draw_specs(cls, n_scenes, seed=seed, kind="type1", mode=mode)]
    data = TrainingSet()
    for spec in tqdm(specs, desc="training scenes", unit="scene", disable=not progress):
        data.add(scenes.render_spec(spec))
    return data


def train(data: TrainingSet, threshold: float = 0.1, max_components: int = 8, outlier_share: float = 0.02,
          reg_covar: float = REG_COVAR) -> dict[str, ObjectGMM]:
    """The 8 O_k-GMMs trained on ``data`` (see :func:`.gmm.train_object_gmm`)."""
    arrays = data.arrays()
    return {c: train_object_gmm(c, arrays[c], threshold, max_components, outlier_share=outlier_share,
                                reg_covar=reg_covar)
            for c in CLASSES}
