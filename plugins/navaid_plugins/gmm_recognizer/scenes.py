"""Training and test scenes of the GMM object recogniser (Ye et al. 2016, §V–VI, Table II),
rendered by the ``sim`` sensor's renderer with per-pixel class labels.

Public interface (stable)
-------------------------
``CLASSES``
    The 8 object types in the paper's order O_1..O_8: doorway, hallway, stairway,
    parallelepiped, monitor, table, ground, wall.
``draw_specs(cls, n, seed=0, kind="type1", mode="tof") -> list[SceneSpec]``
    ``n`` scenes of class ``cls`` (an "O_k-scene": one with object O_k, plus walls and ground).
    ``kind="type1"``: the fixed training scenes; scene j is the same for every ``seed`` and
    every ``n``; ``seed`` 0 gives the training views, any other seed new views (camera and
    noise) of the same scenes — the paper's Type I data ("from the same scenes that were used
    for GMM training"). ``kind="type2"``: unseen scenes (object dimensions, room and camera)
    over the full ranges, a new set for each ``seed``, deterministic per seed. Type I and
    Type II scenes are drawn from disjoint seed streams.
``render_spec(spec) -> LabelledFrame``
    The frame the sim renderer sees in ``spec.mode``: ``"tof"`` = the sim's SR4000-like ToF
    mode (176×144, 43.6°×34.6°, the crc-sim profile's mode) with its noise model (amplitude,
    confidence, range noise ∝ 1/amplitude, flying pixels, and the 5 m phase wrap: surfaces
    farther than 5 m, e.g. a corridor's end or the bottom of a deep stairwell, come back as
    near, low-confidence points, as on the real camera; the rooms are drawn so that the camera
    stands within 4 m of the far wall), or ``"rgbd"`` = the sim's RGB-D default (640×480,
    fx = fy = 525 px, Kinect-like depth noise and holes, 0.5–4.5 m, colour).
``SceneSpec``
    Frozen, JSON-able (:meth:`SceneSpec.to_dict`) description of one scene: class, kind,
    index, the main object's drawn ``dims``, the room ``layout``, the camera (``mount``,
    ``camera_height`` m, ``pitch`` rad down, ``yaw`` rad from +x, ``position`` (x, y) m,
    ``aim`` point) and ``mode``. ``dataclasses.replace(spec, mode="rgbd")`` renders the same
    scene and view in the other mode.
``LabelledFrame``
    ``frame`` (a navaid :class:`~navaid.Frame`: intrinsics, ``depth`` m along z (0 = invalid),
    ToF ``amplitude``/``confidence``/``points`` or RGB-D ``color``, one IMU sample whose
    accelerometer reads the specific force (gravity, +9.81 m/s² up) in the camera frame,
    ``ground_truth_pose`` = T_world_camera and the sim ``truth`` dict), ``labels`` H×W uint8
    object ids (0 = none), ``label_names`` {id: class}, :attr:`~LabelledFrame.class_labels`
    H×W uint8 index into ``CLASSES`` (``NO_CLASS`` = 255 for none), ``points_camera`` H×W×3
    float32 camera-frame points (m, NaN where invalid), ``objects`` (:class:`ObjectTruth`:
    class, T_world_object, T_camera_object, extent, parameters, label ids) and ``spec``.
``save_preview(frames, path)``
    A PNG panel of depth and labels of a few rendered scenes (matplotlib only).

World = the sim's absolute frame (z up, floor at z = 0, walls axis-aligned, the camera looking
along +x within ±35°); camera frame OpenCV (x right, y down, z forward).

How the labels map to Table II's objects (the paper's models, §V-B, Fig. 6)
---------------------------------------------------------------------------
A pixel's label is the object whose plane it sees, such that each plane patch the segmentation
finds carries one class:

* ``doorway`` — the whole wall the opening is cut in: its two coplanar pieces beside the opening
  (the pair HLF-1 "co-planar with distance d" relates, d = the door width), the lintel above the
  opening and the jambs' faces. The door leaf (open 90°, or ajar 20–70°, swung into either
  room) is not part of Table II's doorway model: its pixels are unlabelled (0, ignored).
* ``hallway`` — the corridor's two parallel, face-to-face side walls (HLF-2 "parallel face-to-face
  with distance d", d = the hallway width); the corridor's end walls are ``wall``.
* ``stairway`` — the flight's risers and treads (HLF-3 "step-shape with distance d"; for stairs
  up the top landing is the last tread). The stairwell's side/end walls and the wall it opens in
  are ``wall``; for stairs down the lower landing is ``ground``.
* ``parallelepiped`` — every face of each box (HLF-4, three mutually perpendicular faces); a stack
  has one label id per box.
* ``table`` — the table's top and its edge and leg faces (HLF-6 "above-with-distance d", d = the
  height of the top above the ground); in monitor scenes the desk is a ``table``.
* ``monitor`` — the monitor's screen, bezel, stand and foot (HLF-5 "side-above" the desk top).
* ``ground`` — the walkable floors (and lower landings); ``wall`` — every other wall.
* The ceiling (present in every scene, in the wall's material) is unlabelled (0).

Speed: building a scene's render geometry costs more than the render itself (the sim's texture
mipmaps are computed per geometry); a spec's geometry is cached, so rendering one spec in both
modes builds it once. Texture seeds come from a small fixed pool (0 for Type I, 1 for Type II)
so the sim's texture cache serves every scene after the first few.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

from navaid import Frame, Intrinsics
from navaid_plugins.sim.noise import KinectModel, NoiseBank, ToFModel, kinect_depth, tof_measure
from navaid_plugins.sim.render import SceneGeometry, camera_rays, render
from navaid_plugins.sim.scene import Scene
from navaid_plugins.sim.sensor import RGBD_INTRINSICS, TOF_INTRINSICS, TOF_RANGE_M
from navaid_plugins.sim.trajectory import imu_samples
from navaid_plugins.sim.truth import SceneTruth

from .scenes_camera import camera_pose, draw_camera
from .scenes_sites import BUILD, DRAW, RANGES, ObjectPart

__all__ = [
    "CLASSES",
    "NO_CLASS",
    "KINDS",
    "MODES",
    "RANGES",
    "SceneSpec",
    "ObjectTruth",
    "LabelledFrame",
    "draw_specs",
    "build_scene",
    "render_spec",
    "save_preview",
]

#: The recogniser's 8 object types, in the paper's order O_1..O_8.
CLASSES = ("doorway", "hallway", "stairway", "parallelepiped", "monitor", "table", "ground", "wall")
#: ``class_labels`` value of pixels that belong to no class.
NO_CLASS = 255
KINDS = ("type1", "type2")
MODES = ("tof", "rgbd")
#: texture seed of each kind's scenes (appearance only; geometry comes from the scene seeds).
TEXTURE_SEED = {"type1": 0, "type2": 1}
#: first word of every scene's seed entropy (keeps these streams apart from other users).
_TAG = 0x6D3E5
_KIND_CODE = {"type1": 1, "type2": 2}
#: the sim sensor's noise settings: IMU white noise (gyro rad/s, accel m/s²), colour noise (grey levels).
IMU_SIGMA = (0.003, 0.03)
COLOR_SIGMA = 2.0
#: the sim sensor's default ``raycast_stride`` (coarse-to-fine casting, both modes).
RAYCAST_STRIDE = 2


@dataclass(frozen=True)
class SceneSpec:
    """One recogniser scene and view; see the module docstring. Angles in radians, lengths in
    metres, world = absolute frame. ``scene_entropy``/``view_entropy`` seed the random parts
    that are not stored (texture offsets; sensor noise)."""

    cls: str
    kind: str
    index: int
    seed: int
    dims: dict
    layout: dict
    mount: str
    camera_height: float
    pitch: float
    yaw: float
    position: tuple[float, float]
    aim: tuple[float, float, float]
    mode: str = "tof"
    scene_entropy: tuple[int, ...] = ()
    view_entropy: tuple[int, ...] = ()

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch)

    @property
    def world_from_camera(self) -> np.ndarray:
        """T_world_camera (4×4)."""
        return camera_pose(self.camera_height, self.pitch, self.yaw, *self.position)

    @property
    def texture_seed(self) -> int:
        return TEXTURE_SEED[self.kind]

    def to_dict(self) -> dict:
        return json.loads(json.dumps(dataclasses.asdict(self)))


@dataclass
class ObjectTruth:
    """A ground-truth object: ``cls``; ``T_world_object`` and ``T_camera_object`` (4×4) with the
    object frame per class: doorway — middle of the opening (x through the wall, away from the
    camera's room); hallway — middle of the corridor at half its height (x along it); stairway —
    the middle of the foot of the first riser (up) or of the floor edge (down), x along the
    flight; table — the middle of the top's upper face; monitor — the screen's centre, x out of
    the screen; parallelepiped — the box's centre, its own axes; wall — the middle of the far
    wall's inner face at the floor, x into the wall; ground — the room's floor centre.
    ``extent`` (3,) m along the object's x, y, z (stairway z < 0 for stairs down), ``params``
    the drawn dimensions, ``label_ids`` the ids in ``labels`` of its planes."""

    cls: str
    T_world_object: np.ndarray
    T_camera_object: np.ndarray
    extent: np.ndarray
    params: dict
    label_ids: tuple[int, ...]

    @property
    def distance(self) -> float:
        """Horizontal distance (m) from the camera to the object's origin."""
        return float(np.hypot(*self.T_camera_object[[0, 2], 3]))


@dataclass
class LabelledFrame:
    """A rendered scene with per-pixel labels; see the module docstring."""

    spec: SceneSpec
    frame: Frame
    labels: np.ndarray
    label_names: dict[int, str]
    points_camera: np.ndarray
    objects: list[ObjectTruth] = field(default_factory=list)

    @property
    def class_labels(self) -> np.ndarray:
        """H×W uint8 index into :data:`CLASSES` per pixel, :data:`NO_CLASS` where none."""
        lut = np.full(256, NO_CLASS, np.uint8)
        for i, name in self.label_names.items():
            if name in CLASSES:
                lut[i] = CLASSES.index(name)
        return lut[self.labels]

    def class_fractions(self) -> dict[str, float]:
        """Fraction of the image's pixels per class (classes absent from the view omitted)."""
        counts = np.bincount(self.class_labels.reshape(-1), minlength=256)
        total = self.labels.size
        return {c: counts[k] / total for k, c in enumerate(CLASSES) if counts[k]}


# -- drawing ---------------------------------------------------------------------------------------
def _check(cls: str, kind: str, mode: str) -> None:
    if cls not in CLASSES:
        raise ValueError(f"unknown class {cls!r}; valid: {', '.join(CLASSES)}")
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r}; valid: {', '.join(KINDS)}")
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; valid: {', '.join(MODES)}")


def draw_specs(cls: str, n: int, seed: int = 0, kind: Literal["type1", "type2"] = "type1", mode: str = "tof") -> list[SceneSpec]:
    """``n`` scene specs of class ``cls`` (see the module docstring for Type I and Type II)."""
    _check(cls, kind, mode)
    if n < 0 or seed < 0:
        raise ValueError("n and seed must be ≥ 0")
    c = CLASSES.index(cls)
    out = []
    for j in range(n):
        if kind == "type1":
            scene_entropy = (_TAG, _KIND_CODE[kind], c, j)
            view_entropy = (*scene_entropy, seed, 1)
        else:
            scene_entropy = (_TAG, _KIND_CODE[kind], seed, c, j)
            view_entropy = (*scene_entropy, 1)
        dims, layout = DRAW[cls](np.random.default_rng(list(scene_entropy)))
        site = _site(cls, dims, layout, scene_entropy)
        cam = draw_camera(site, np.random.default_rng(list(view_entropy)))
        out.append(SceneSpec(cls, kind, j, seed, dims, layout, cam["mount"], cam["height"], cam["pitch"], cam["yaw"],
                             tuple(cam["position"]), tuple(cam["aim"]), mode, scene_entropy, view_entropy))
    return out


def _site(cls: str, dims: dict, layout: dict, scene_entropy: tuple[int, ...]):
    return BUILD[cls](dims, layout, np.random.default_rng([*scene_entropy, 7]))


def build_scene(spec: SceneSpec) -> tuple[Scene, list[ObjectPart]]:
    """The sim :class:`~navaid_plugins.sim.scene.Scene` of ``spec`` and its ground-truth objects
    (with their sim item indices)."""
    site = _site(spec.cls, spec.dims, spec.layout, spec.scene_entropy)
    start = (spec.position[0], spec.position[1], spec.yaw)
    return Scene(f"gmm-{spec.cls}-{spec.kind}-{spec.index}", site.items, start=start), site.objects


# -- rendering -------------------------------------------------------------------------------------
_GEOMETRY: OrderedDict[tuple, tuple[Scene, list[ObjectPart], SceneGeometry, SceneTruth]] = OrderedDict()
_GEOMETRY_CACHE = 4


def _scene_geometry(spec: SceneSpec) -> tuple[Scene, list[ObjectPart], SceneGeometry, SceneTruth]:
    key = (spec.cls, spec.kind, json.dumps([spec.dims, spec.layout, list(spec.scene_entropy)], sort_keys=True))
    if key in _GEOMETRY:
        _GEOMETRY.move_to_end(key)
        return _GEOMETRY[key]
    scene, objects = build_scene(spec)
    value = (scene, objects, SceneGeometry(scene, spec.texture_seed), SceneTruth(scene))
    _GEOMETRY[key] = value
    while len(_GEOMETRY) > _GEOMETRY_CACHE:
        _GEOMETRY.popitem(last=False)
    return value


@lru_cache(maxsize=2)
def _bank(seed: int) -> NoiseBank:
    return NoiseBank(seed)


@lru_cache(maxsize=4)
def _rays(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(ray norms (H, W), unit rays (H, W, 3)) float32 of the z = 1 camera rays."""
    rays = camera_rays(intr)
    norm = np.linalg.norm(rays, axis=-1).astype(np.float32)
    return norm, (rays / norm[..., None]).astype(np.float32)


def render_spec(spec: SceneSpec) -> LabelledFrame:
    """Render ``spec`` in ``spec.mode`` with the sim's renderer and noise models."""
    _check(spec.cls, spec.kind, spec.mode)
    scene, objects, geom, truth_model = _scene_geometry(spec)
    T = spec.world_from_camera
    tof = spec.mode == "tof"
    intr = TOF_INTRINSICS if tof else RGBD_INTRINSICS
    rng = np.random.default_rng([*spec.view_entropy, 0xF4A3])
    bank = _bank(spec.texture_seed)
    r = render(geom, T, intr, RAYCAST_STRIDE, None if tof else bank.normal, bank.offset(rng), 0.0 if tof else COLOR_SIGMA)
    kinect = KinectModel()
    truth = truth_model.view(T, intr, sensed_range_m=TOF_RANGE_M if tof else kinect.max_depth_m)
    label_names = scene.label_names()
    truth.update(labels=r.labels, label_names=label_names, obstacles=list(truth_model.obstacles), walls=list(truth_model.walls),
                 floorplan=truth_model.floorplan, depth_clean=r.depth, scene=scene.name, time=0.0)
    imu = imu_samples(lambda t: T, -1e-6, 0.0, 200.0, rng, *IMU_SIGMA)
    frame = Frame(index=spec.index, timestamp=0.0, intrinsics=intr, ground_truth_pose=T, truth=truth, imu=imu)
    norm, unit = _rays(intr)
    if tof:
        rng_m, amp, conf = tof_measure(r.depth, r.cos_incidence, r.ir, norm, ToFModel(), bank, rng, True)
        frame.points = unit * rng_m[..., None]
        frame.depth = frame.points[..., 2].copy()
        frame.amplitude, frame.confidence = amp, conf
        points = np.where((rng_m > 0)[..., None], frame.points, np.nan).astype(np.float32)
    else:
        frame.color = r.color
        frame.depth = kinect_depth(r.depth, r.cos_incidence, r.ir, intr.fx, kinect, bank, rng)
        rays = camera_rays(intr)
        points = np.where((frame.depth > 0)[..., None], rays * frame.depth[..., None], np.nan).astype(np.float32)
    ids = scene.item_label_ids()
    T_camera_world = np.linalg.inv(T)
    truths = [
        ObjectTruth(o.cls, o.T_world_object, T_camera_world @ o.T_world_object, o.extent, o.params,
                    tuple(ids[k][0] for k in o.items if ids[k][0]))
        for o in objects
    ]
    return LabelledFrame(spec, frame, r.labels, label_names, points, truths)


# -- preview ---------------------------------------------------------------------------------------
CLASS_COLORS = {
    "doorway": "#e6194b",
    "hallway": "#3cb44b",
    "stairway": "#ffe119",
    "parallelepiped": "#f58231",
    "monitor": "#911eb4",
    "table": "#46f0f0",
    "ground": "#4363d8",
    "wall": "#bcbcbc",
}


def _describe(spec: SceneSpec) -> str:
    d = spec.dims
    parts = {
        "stairway": lambda: f"{'up' if d['up'] else 'down'} {d['steps']}×{d['riser']:.2f}/{d['tread']:.2f} w{d['width']:.2f}",
        "doorway": lambda: f"{d['width']:.2f}×{d['height']:.2f} {d['leaf']}",
        "hallway": lambda: f"w{d['width']:.2f}",
        "table": lambda: f"h{d['height']:.2f} {d['top_length']:.2f}×{d['top_depth']:.2f}",
        "monitor": lambda: f"{d['inches']:.0f}in desk {d['desk_height']:.2f}",
        "parallelepiped": lambda: f"{d['count']} box{'es' if d['count'] > 1 else ''}",
    }
    what = parts[spec.cls]() if spec.cls in parts else ""
    return f"{spec.cls} {what}\n{spec.mount} {spec.camera_height:.2f} m, pitch {spec.pitch_deg:.0f}°"


def save_preview(frames: list[LabelledFrame], path: str | Path, columns: int = 4) -> Path:
    """Save a PNG panel: for each frame its depth (m) above its class labels (colours in the
    legend). Needs only matplotlib."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cols = min(columns, len(frames))
    rows = 2 * math.ceil(len(frames) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    cmap = ListedColormap([CLASS_COLORS[c] for c in CLASSES] + ["black"])
    for k, lf in enumerate(frames):
        r, c = 2 * (k // cols), k % cols
        depth = np.where(lf.frame.depth > 0, lf.frame.depth, np.nan)
        axes[r, c].imshow(depth, cmap="viridis", vmin=0, vmax=5)
        axes[r, c].set_title(_describe(lf.spec), fontsize=7)
        cl = lf.class_labels.astype(np.int16)
        cl[cl == NO_CLASS] = len(CLASSES)
        axes[r + 1, c].imshow(cl, cmap=cmap, vmin=-0.5, vmax=len(CLASSES) + 0.5, interpolation="nearest")
    for ax in axes.reshape(-1):
        ax.set_xticks([])
        ax.set_yticks([])
    fig.legend(handles=[Patch(color=CLASS_COLORS[c], label=c) for c in CLASSES] + [Patch(color="black", label="none")],
               loc="lower center", ncol=9, fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _main(argv: list[str] | None = None) -> None:
    """``python -m navaid_plugins.gmm_recognizer.scenes [--out P] [--kind K] [--seed S]
    [--mode M] [--n N] [--classes ...]``: render N scenes per class, print the seconds per
    scene (wall and CPU, median) and save a preview panel."""
    import argparse
    import time

    p = argparse.ArgumentParser(description=_main.__doc__)
    p.add_argument("--out", default="gmm-scenes-preview.png")
    p.add_argument("--kind", default="type2", choices=KINDS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mode", default="tof", choices=MODES)
    p.add_argument("--n", type=int, default=2)
    p.add_argument("--classes", nargs="*", default=list(CLASSES))
    a = p.parse_args(argv)
    frames, wall, cpu = [], [], []
    for cls in a.classes:
        for spec in draw_specs(cls, a.n, a.seed, a.kind, a.mode):
            t0, c0 = time.perf_counter(), time.process_time()
            frames.append(render_spec(spec))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
    print(f"{len(frames)} scenes ({a.mode}): {np.median(wall):.3f} s wall, {np.median(cpu):.3f} s CPU per scene (median)")
    print(f"preview: {save_preview(frames, a.out)}")


if __name__ == "__main__":
    _main()
