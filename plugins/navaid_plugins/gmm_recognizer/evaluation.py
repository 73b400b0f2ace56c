"""Success rates of object recognition as in Table II of Ye et al. 2016.

For each object type O_k, ``n_scenes`` O_k-scenes are recognised (Type I: the training scenes
and views; Type II: unseen scenes drawn over the full ranges for ``seed``). A scene is a success
when the recogniser reports an object of class O_k whose pixels are mostly (majority of its
patches' pixels) of the scene's O_k object class, i.e. it detected and labelled the object
correctly. The success rate of O_k is the fraction of its scenes that are successes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from . import scenes
from .dataset import NO_CLASS
from .gmm import CLASSES, PlaneClassifier
from .recognizer import Analysis, recognise

__all__ = ["scene_success", "success_rates", "EvalResult"]


def scene_success(analysis: Analysis, class_labels: np.ndarray, target: str) -> bool:
    """True when ``analysis`` holds a correctly labelled object of class ``target``."""
    step = analysis.cloud.step
    grid = class_labels[::step, ::step].reshape(-1)
    k = CLASSES.index(target)
    for obj in analysis.objects:
        if obj.cls != target:
            continue
        pix = np.concatenate([analysis.patches[i].pixels for i in obj.patches])
        counts = np.bincount(grid[pix], minlength=NO_CLASS + 1)
        if int(np.argmax(counts)) == k:
            return True
    return False


@dataclass
class EvalResult:
    """Success rate per class, the scenes evaluated per class, and the CPU time per frame (ms) of
    segmentation + features + classification."""

    rates: dict[str, float]
    n_scenes: int
    cpu_ms: list[float]

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.rates.values())))


def success_rates(classifier: PlaneClassifier, kind: str, seed: int, n_scenes: int, mode: str = "tof", progress: bool = True) -> EvalResult:
    """Table II's success rates on ``n_scenes`` scenes per class (see the module docstring)."""
    specs = [s for cls in CLASSES for s in scenes.draw_specs(cls, n_scenes, seed=seed, kind=kind, mode=mode)]
    hits = {c: 0 for c in CLASSES}
    cpu = []
    for spec in tqdm(specs, desc=f"{kind} scenes", unit="scene", disable=not progress):
        lf = scenes.render_spec(spec)
        t0 = time.thread_time()
        a = recognise(lf.frame, classifier)
        cpu.append(1e3 * (time.thread_time() - t0))
        hits[spec.cls] += scene_success(a, lf.class_labels, spec.cls)
    return EvalResult({c: hits[c] / n_scenes for c in CLASSES}, n_scenes, cpu)
