"""The recognition pipeline of Fig. 5 on one frame: organised cloud → NCC-RANSAC planes → level
frame and ground → BFs, LLF matrices, HLFs and Q_1…Q_6 → GMM-PC → RPC objects.

:func:`analyse` stops before the classifier (training uses it); :func:`recognise` runs all of it.
Patches smaller than ``MIN_CLASSIFIED_AREA_M2`` are left unclassified (our choice: such fragments
are range noise or the edges of larger planes).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from navaid import Floor, Frame

from .cloud import OrganisedCloud, organised_cloud
from .clustering import RecognisedObject, cluster_planes
from .gmm import PlaneClassifier, PlaneLabel
from .hlf import HlfResult, extract_hlf
from .llf import LLF, compute_llf
from .ncc_ransac import NccRansacParams, PlaneSegment, segment_planes
from .patches import Patch, make_patches
from .up import LevelFrame, ground_height, level_frame, up_from_imu, up_from_planes

__all__ = ["Analysis", "analyse", "recognise", "MIN_CLASSIFIED_AREA_M2"]

#: patches smaller than this (m²) are fragments (range noise, edges): not classified, not trained on.
MIN_CLASSIFIED_AREA_M2 = 0.03


@dataclass
class Analysis:
    """Everything measured on one frame; ``labels``/``objects`` are filled by :func:`recognise`.
    ``ground_index`` is the patch taken as the ground (None when none was seen);
    ``timings_ms`` per stage."""

    cloud: OrganisedCloud
    segments: list[PlaneSegment]
    level: LevelFrame
    ground_index: int | None
    patches: list[Patch]
    llf: LLF
    hlf: HlfResult
    labels: list[PlaneLabel] = field(default_factory=list)
    objects: list[RecognisedObject] = field(default_factory=list)
    timings_ms: dict[str, float] = field(default_factory=dict)


def _up(frame: Frame, segments: list[PlaneSegment], areas: list[float], world_from_camera: np.ndarray | None) -> tuple[np.ndarray, str]:
    if world_from_camera is not None:
        return np.asarray(world_from_camera, float)[2, :3], "world"
    imu = up_from_imu(frame.imu or [])
    if imu is not None:
        return imu, "imu"
    plane = up_from_planes([s.plane[:3] for s in segments], areas)
    if plane is not None:
        return plane, "plane"
    return np.array([0.0, -1.0, 0.0]), "default"


def analyse(
    frame: Frame,
    floor: Floor | None = None,
    world_from_camera: np.ndarray | None = None,
    params: NccRansacParams = NccRansacParams(),
    max_width: int = 176,
    default_height_m: float = 0.8,
) -> Analysis:
    """Segment and describe ``frame`` (see the module docstring); ``floor`` and
    ``world_from_camera`` are used when given (see :mod:`.up`)."""
    t = [time.perf_counter()]
    cloud = organised_cloud(frame, max_width=max_width)
    t.append(time.perf_counter())
    segments = segment_planes(cloud, params)
    t.append(time.perf_counter())
    areas = cloud.areas([s.pixels for s in segments], [s.plane[:3] for s in segments])
    up, source = _up(frame, segments, areas, world_from_camera)
    height, ground, ground_source = ground_height(up, [s.plane for s in segments], areas, [s.points for s in segments], floor, default_height_m=default_height_m)
    level = level_frame(up, height, source)
    patches = make_patches(cloud, segments, areas, level)
    llf = compute_llf(patches)
    hlf = extract_hlf(patches, llf, ground, ground_source)
    t.append(time.perf_counter())
    timings = {name: 1e3 * (b - a) for name, a, b in zip(("cloud", "segmentation", "features"), t, t[1:])}
    return Analysis(cloud, segments, level, ground, patches, llf, hlf, timings_ms=timings)


def recognise(frame: Frame, classifier: PlaneClassifier, **kwargs) -> Analysis:
    """:func:`analyse` then the GMM-PC and RPC; keyword arguments go to :func:`analyse`."""
    a = analyse(frame, **kwargs)
    t0 = time.perf_counter()
    a.labels = [classifier.classify(p.bf, v) if p.A >= MIN_CLASSIFIED_AREA_M2 else PlaneLabel(None) for p, v in zip(a.patches, a.hlf.vectors)]
    a.objects = cluster_planes(a.patches, a.labels, a.hlf)
    a.timings_ms["classification"] = 1e3 * (time.perf_counter() - t0)
    return a
