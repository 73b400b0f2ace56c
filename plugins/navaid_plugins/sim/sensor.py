"""The ``sim`` sensor: a head- (or cane-) mounted camera walking through a ray-cast indoor scene.

Modes: ``rgbd`` (640×480, fx = fy = 525 px, Kinect-like depth) and ``tof`` (176×144 SR4000-like:
43.6°×34.6° field of view, amplitude, confidence and XYZ points). Every frame carries
``ground_truth_pose`` (T_world_camera, world = absolute frame) and ``truth`` (the sim
ground-truth contract, see :mod:`navaid_plugins.sim.truth` and ``docs/sim.md``), and IMU samples
(gyro and specific force in the camera frame) since the previous frame.

Walkers: ``trajectory`` walks the scene's ``straight``, ``turn`` or ``loop`` path (or custom
``waypoints``), ``still`` stands, ``look-around`` turns the head in place; ``follow-guidance``
steers towards the previous frame's ``guidance.heading`` and ends the stream once
``guidance.arrived`` (it then ``uses`` ``guidance``; the core feeds it back one frame late).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from navaid import Frame, Intrinsics, PluginConfig, Sensor, SensorError

from . import builtin
from .bands import RowBands
from .noise import KinectModel, NoiseBank, ToFModel, kinect_depth, tof_measure
from .render import SceneGeometry, camera_rays, render
from .scene import Path2D, Scene
from .scene_yaml import load_scene
from .stages import StageClock
from .trajectory import Head, LookAround, PathWalk, imu_samples
from .truth import SceneTruth
from .walker import GuidedWalker

__all__ = ["SimSensor", "SimConfig", "make_scene", "RGBD_INTRINSICS", "TOF_INTRINSICS"]

#: the SR4000's unambiguous range at 30 MHz (m): the free space a ToF camera can observe.
TOF_RANGE_M = 5.0
RGBD_INTRINSICS = Intrinsics(width=640, height=480, fx=525.0, fy=525.0, cx=319.5, cy=239.5)
#: SR4000: 176×144 px over 43.6° × 34.6°.
TOF_INTRINSICS = Intrinsics(
    width=176,
    height=144,
    fx=88.0 / math.tan(math.radians(43.6 / 2)),
    fy=72.0 / math.tan(math.radians(34.6 / 2)),
    cx=87.5,
    cy=71.5,
)

_CACHE: OrderedDict[tuple, tuple[SceneGeometry, SceneTruth]] = OrderedDict()
_CACHE_SIZE = 8


class SimConfig(PluginConfig):
    scene: str = Field("corridor", description=f"built-in scene ({', '.join(builtin.BUILTIN_SCENES)}) or a scene YAML file (see docs/sim.md)")
    seed: int = Field(0, ge=0, description="random seed (integer ≥ 0): scene dimensions, clutter, textures and noise; the same seed gives the same frames")
    trajectory: Literal["straight", "turn", "loop", "still", "look-around"] = Field(
        "straight", description="scripted walk: the scene's straight, turn (90°) or closed loop path; still; or look-around (turning the head in place for 12 s)"
    )
    waypoints: list[tuple[float, float]] | None = Field(
        None, description="custom path (x, y) m in the world frame replacing `trajectory`'s path (≥ 2 points)"
    )
    closed: bool = Field(False, description="the custom waypoints form a loop (first point mid-edge)")
    laps: int = Field(1, ge=1, le=20, description="times a loop is walked (count, 1–20)")
    walker: Literal["trajectory", "follow-guidance"] = Field(
        "trajectory", description="trajectory: scripted; follow-guidance: steer to the previous frame's guidance.heading, stop when guidance.arrived"
    )
    mode: Literal["rgbd", "tof"] = Field("rgbd", description="rgbd: colour + Kinect-like depth; tof: SR4000-like amplitude, confidence, points and depth")
    width: int | None = Field(None, ge=16, le=4096, description="image width (px); default 640 (rgbd) or 176 (tof)")
    height: int | None = Field(None, ge=16, le=4096, description="image height (px); default 480 (rgbd) or 144 (tof)")
    fx: float | None = Field(None, gt=0, description="focal length x (px); default 525 (rgbd) or from the SR4000's 43.6° FoV (tof), scaled with the width")
    fy: float | None = Field(None, gt=0, description="focal length y (px); default 525 (rgbd) or from the SR4000's 34.6° FoV (tof), scaled with the height")
    fps: float = Field(30.0, gt=0, le=120, description="frame rate (Hz, ≤ 120)")
    frames: int | None = Field(None, ge=1, description="number of frames; default: the whole walk (follow-guidance: until arrival or max_duration_s)")
    max_duration_s: float = Field(180.0, gt=0, description="follow-guidance: end the run after this long (s) if not arrived")
    speed: float = Field(1.0, gt=0, le=2.0, description="walking speed (m/s; people walk at 0.5–1.2)")
    turn_rate_deg: float = Field(90.0, gt=0, le=360, description="largest yaw rate while walking (deg/s); corners are rounded to speed / rate")
    camera_height: float = Field(1.65, ge=0.2, le=2.2, description="camera height above the floor (m; head 1.5–1.8, cane 0.6–1.0)")
    pitch_deg: float = Field(15.0, ge=-10, le=70, description="camera pitch, positive down (deg; 0–40 in use)")
    head_motion: float = Field(1.0, ge=0, le=3, description="scale of the walking head motion (bob 2 cm, sway 1.5 cm, ±1° pitch/roll); 0 = rigid")
    feature_sparse: bool = Field(False, description="built-in scenes: plain painted walls and concrete floors (few image features)")
    clutter: float = Field(1.0, ge=0, le=3, description="built-in scenes: amount of clutter (×, 0 = none)")
    noise: bool = Field(True, description="sensor noise (depth, colour, ToF, IMU); off gives exact measurements")
    depth_min: float = Field(0.5, ge=0, description="rgbd: nearest measured depth (m)")
    depth_max: float = Field(4.5, gt=0, description="rgbd: farthest measured depth (m)")
    color_noise: float = Field(2.0, ge=0, le=50, description="rgbd: colour noise standard deviation (grey levels of 255)")
    tof_wrap: bool = Field(True, description="tof: ranges beyond the 5 m ambiguity range wrap around as on the SR4000")
    min_confidence: float = Field(
        0.0, ge=0.0, le=1.0,
        description="tof: pixels whose confidence (0–1) is below this get depth 0 and zero points, as the sr4000 sensor's "
        "option of the same name (wrapped far ranges have low confidence)",
    )
    imu_rate: float = Field(200.0, ge=0, le=2000, description="IMU sample rate (Hz); 0 = no IMU")
    render_threads: int = Field(
        2, ge=1, le=8, description="threads shading an rgbd frame in row bands (count, 1–8; Open3D's ray casting uses every core anyway)"
    )
    prerender: bool = Field(
        False,
        description="render the whole scripted walk when the sensor opens (a progress line per 10 %), so that a realtime "
        "run measures the pipeline and not the renderer, as with a camera; memory: about 3.7 MB (rgbd) or 0.8 MB (tof) "
        "per frame; not with walker: follow-guidance",
    )
    raycast_stride: Literal[1, 2] = Field(
        2, description="1 = Open3D casts every pixel; 2 = coarse to fine: every 16th pixel, then only the pixels that face edges or disagreeing samples leave open (the same image up to coplanar faces, 5-10× fewer rays)"
    )

    @model_validator(mode="after")
    def _check(self) -> SimConfig:
        if self.depth_min >= self.depth_max:
            raise ValueError("depth_min must be below depth_max")
        if self.waypoints is not None and len(self.waypoints) < 2:
            raise ValueError("waypoints needs at least two points")
        if self.prerender and self.walker == "follow-guidance":
            raise ValueError("prerender needs a scripted walk: a follow-guidance walker's path depends on the guidance it gets")
        return self


def make_scene(name: str, seed: int = 0, feature_sparse: bool = False, clutter: float = 1.0) -> Scene:
    """A built-in scene by name, or a scene YAML file by path."""
    if name in builtin.BUILTIN_SCENES:
        return builtin.build(name, seed, feature_sparse, clutter)
    path = Path(name).expanduser()
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.exists():
            raise SensorError(f"sim scene file {path} does not exist")
        try:
            return load_scene(path, seed)
        except ValueError as exc:
            raise SensorError(str(exc)) from exc
    raise SensorError(f"unknown sim scene {name!r}; built-in: {', '.join(builtin.BUILTIN_SCENES)}, or a .yaml file")


def _geometry(scene: Scene, seed: int) -> tuple[SceneGeometry, SceneTruth]:
    key = (scene.fingerprint(), seed)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    value = (SceneGeometry(scene, seed), SceneTruth(scene))
    _CACHE[key] = value
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


RGBD_FIELDS = ("color", "depth", "imu", "ground_truth_pose", "truth")
TOF_FIELDS = ("depth", "amplitude", "confidence", "points", "imu", "ground_truth_pose", "truth")


class SimSensor(Sensor):
    """Synthetic indoor scenes ray-cast with Open3D, seen by a walking head- or cane-mounted
    RGB-D or ToF camera, with exact ground truth (see the module docstring).

    ``uses``: ``guidance`` with ``walker: follow-guidance`` (heading to steer to, ``arrived``
    to stop); without guidance the walker keeps its heading.
    """

    name = "sim"
    Config = SimConfig
    live = False
    provides = ("color", "depth", "amplitude", "confidence", "points", "imu", "ground_truth_pose", "truth")

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        c = self.config
        self.provides = RGBD_FIELDS if c.mode == "rgbd" else TOF_FIELDS
        self.uses = ("guidance",) if c.walker == "follow-guidance" else ()
        self.scene = make_scene(c.scene, c.seed, c.feature_sparse, c.clutter)
        self.intrinsics = self._intrinsics()
        self.dt = 1.0 / c.fps
        self.head = Head(c.camera_height, math.radians(c.pitch_deg), c.head_motion)
        self.walker: GuidedWalker | None = None
        self.motion = self._motion()
        self._n_frames = self._frame_count()
        self._i = 0
        self._geom: SceneGeometry | None = None
        #: the prerendered walk (``prerender``), oldest first
        self._rendered: deque[Frame] | None = None
        self._truth: SceneTruth | None = None
        self._render_ms: list[float] = []
        #: wall and CPU ms per stage of the latest frame (see :mod:`.stages`)
        self.clock = StageClock()
        self._stage_ms: list[dict[str, float]] = []
        self._recast: list[float] = []
        self._min_clearance = math.inf
        self._collision_frames = 0

    # -- set-up ---------------------------------------------------------------------------------
    def _intrinsics(self) -> Intrinsics:
        c = self.config
        base = RGBD_INTRINSICS if c.mode == "rgbd" else TOF_INTRINSICS
        w, h = c.width or base.width, c.height or base.height
        fx = c.fx or base.fx * w / base.width
        fy = c.fy or base.fy * h / base.height
        return Intrinsics(width=w, height=h, fx=fx, fy=fy, cx=(w - 1) / 2, cy=(h - 1) / 2)

    def _motion(self):
        c = self.config
        sx, sy, syaw = self.scene.start
        turn_radius = c.speed / math.radians(c.turn_rate_deg)
        if c.walker == "follow-guidance":
            self.walker = GuidedWalker(sx, sy, syaw, c.speed, math.radians(c.turn_rate_deg), self.dt)
            return self.walker
        if c.trajectory == "still":
            return LookAround(sx, sy, syaw, duration=10.0, amplitude=0.0)
        if c.trajectory == "look-around":
            return LookAround(sx, sy, syaw)
        if c.waypoints is not None:
            path = Path2D(np.asarray(c.waypoints, float), c.closed)
        elif c.trajectory in self.scene.paths:
            path = self.scene.paths[c.trajectory]
        elif c.trajectory == "straight":
            path = self._straight_ahead()
        else:
            raise SensorError(f"scene {self.scene.name!r} has no {c.trajectory!r} path (it has: {', '.join(self.scene.paths) or 'none'})")
        walk = PathWalk(path, c.speed, turn_radius, c.laps)
        if walk.closed:
            # whole number of frames per walk, so that the last frame is the first pose again
            n = max(1, round(walk.duration * c.fps))
            walk = PathWalk(path, walk.length * walk.laps * c.fps / n, turn_radius, c.laps)
            self.head = self.head.periodic(walk.duration)
        return walk

    def _straight_ahead(self) -> Path2D:
        """For scenes without a ``straight`` path: from the start along its heading until 0.6 m
        before the first wall or obstacle (at most 10 m)."""
        sx, sy, syaw = self.scene.start
        truth = SceneTruth(self.scene)
        d = np.array([math.cos(syaw), math.sin(syaw)])
        length = 0.0
        while length < 10.0 and truth.clearance((sx + d[0] * (length + 0.05), sy + d[1] * (length + 0.05))) > 0.6:
            length += 0.05
        if length < 0.1:
            raise SensorError(f"scene {self.scene.name!r}: no room to walk straight ahead from the start")
        return Path2D([(sx, sy), (sx + d[0] * length, sy + d[1] * length)])

    def _frame_count(self) -> int:
        c = self.config
        if c.frames is not None:
            return c.frames
        if self.walker is not None:
            return int(math.floor(c.max_duration_s * c.fps)) + 1
        return int(math.floor(self.motion.duration * c.fps + 1e-6)) + 1

    def open(self) -> None:
        c = self.config
        self._geom, self._truth = _geometry(self.scene, c.seed)
        self._bank = NoiseBank(c.seed)
        self._kinect = KinectModel(min_depth_m=c.depth_min, max_depth_m=c.depth_max)
        self._tof = ToFModel(wrap=c.tof_wrap)
        self._bands = RowBands(c.render_threads if c.mode == "rgbd" else 1)
        rays = camera_rays(self.intrinsics)
        self._ray_norm = np.linalg.norm(rays, axis=-1).astype(np.float32)
        self._unit_rays = (rays / self._ray_norm[..., None]).astype(np.float32)
        if c.prerender:
            self._rendered = self._render_walk()

    def _render_walk(self) -> deque[Frame]:
        """Every frame of the scripted walk, rendered now with its truth polygons (see
        ``prerender``)."""
        frames: deque[Frame] = deque()
        t0 = time.perf_counter()
        while (frame := self._next()) is not None:
            frame.truth = frame.truth.copy()  # the free-space truth computed now, not when read
            frames.append(frame)
            if self._n_frames >= 10 and len(frames) % max(1, self._n_frames // 10) == 0:
                self.log.info("prerendering the walk: %d of %d frames", len(frames), self._n_frames)
        self.log.info("prerendered %d frames in %.1f s", len(frames), time.perf_counter() - t0)
        return frames

    def expected_frames(self) -> int | None:
        return self._n_frames

    def feedback(self, state) -> None:
        if self.walker is None:
            return
        g = state.guidance
        if g is not None:
            self.walker.steer(g.heading, bool(g.arrived))

    # -- frames ---------------------------------------------------------------------------------
    def pose_at(self, t: float) -> np.ndarray:
        """T_world_camera at time t (s) of the walk (for the walker: within the current frame
        interval)."""
        x, y, yaw = self.motion.body(t)
        return self.head.pose(x, y, yaw, t, self.motion.walking(t))

    def view(self, world_from_camera: np.ndarray, index: int = 0, t: float = 0.0) -> Frame:
        """The frame seen from any camera pose T_world_camera (4×4), with its truth, noise drawn
        for (seed, ``index``) and no IMU; the walk is not advanced (for training sets, tests)."""
        if self._geom is None:
            self.open()
        T = np.asarray(world_from_camera, np.float64)
        self.clock.start()
        return self._render(index, t, T, np.random.default_rng([self.config.seed, index, 0xF4A3]))

    def frame_at(self, index: int) -> Frame:
        """Frame ``index`` of a scripted walk without reading the ones before it (no IMU)."""
        if self.walker is not None:
            raise SensorError("frame_at needs a scripted walker (walker: trajectory)")
        t = index * self.dt
        return self.view(self.pose_at(t), index, t)

    def read(self) -> Frame | None:
        if self._geom is None:
            self.open()
        if self._rendered is not None:
            if not self._rendered:
                return None
            frame = self._rendered.popleft()
            frame.receive_time = time.time()
            return frame
        return self._next()

    def _next(self) -> Frame | None:
        """Render the walk's next frame (None after the last)."""
        c = self.config
        i = self._i
        if i >= self._n_frames:
            return None
        if self.walker is not None and i > 0:
            if self.walker.arrived:
                return None
            self.walker.begin_interval((i - 1) * self.dt)
        t = i * self.dt
        t0 = time.perf_counter()
        self.clock.start()
        T = self.pose_at(t)
        rng = np.random.default_rng([c.seed, i, 0xF4A3])
        self.clock.lap("pose")
        frame = self._render(i, t, T, rng)
        if c.imu_rate > 0:
            sigma = (0.003, 0.03) if c.noise else (0.0, 0.0)
            # the samples since the previous frame; frame 0 gets the one at t = 0
            frame.imu = imu_samples(self.pose_at, t - self.dt if i else t - 1e-6, t, c.imu_rate,
                                    rng if c.noise else None, *sigma)
            self.clock.lap("imu")
        self._render_ms.append((time.perf_counter() - t0) * 1e3)
        self._stage_ms.append(self.clock.wall_ms)
        clearance = frame.truth["clearance"]
        self._min_clearance = min(self._min_clearance, clearance)
        self._collision_frames += clearance < 0.2
        self._i += 1
        return frame

    def _render(self, i: int, t: float, T: np.ndarray, rng: np.random.Generator) -> Frame:
        c = self.config
        intr = self.intrinsics
        tof = c.mode == "tof"
        r = render(
            self._geom, T, intr, c.raycast_stride, None if tof else self._bank.normal,
            self._bank.offset(rng), c.color_noise if (c.noise and not tof) else 0.0, self._bands, self.clock,
        )
        self._recast.append(r.recast_fraction)
        truth = self._truth.view(T, intr, sensed_range_m=TOF_RANGE_M) if tof else self._truth.view(T, intr, sensed_depth_m=c.depth_max)
        truth.update(
            labels=r.labels,
            label_names=self.scene.label_names(),
            obstacles=list(self._truth.obstacles),
            walls=list(self._truth.walls),
            floorplan=self._truth.floorplan,
            depth_clean=r.depth,
            scene=self.scene.name,
            time=t,
        )
        self.clock.lap("truth")
        frame = Frame(index=i, timestamp=t, intrinsics=intr, receive_time=time.time(), ground_truth_pose=T, truth=truth)
        if tof:
            rng_m, amp, conf = tof_measure(r.depth, r.cos_incidence, r.ir, self._ray_norm, self._tof, self._bank, rng, c.noise)
            frame.points = self._unit_rays * rng_m[..., None]
            if c.min_confidence > 0:
                frame.points[conf < c.min_confidence] = 0.0
            frame.depth = frame.points[..., 2].copy()
            frame.amplitude = amp
            frame.confidence = conf
        else:
            frame.color = r.color
            if c.noise:
                frame.depth = kinect_depth(r.depth, r.cos_incidence, r.ir, intr.fx, self._kinect, self._bank, rng, self._bands)
            else:
                frame.depth = np.where((r.depth >= c.depth_min) & (r.depth <= c.depth_max), r.depth, 0.0).astype(np.float32)
        self.clock.lap("noise")
        return frame

    def _close(self) -> None:
        if getattr(self, "_bands", None) is not None:
            self._bands.close()

    def stats(self) -> dict:
        ms = np.asarray(self._render_ms) if self._render_ms else np.zeros(1)
        out = {
            "scene": self.scene.name,
            "seed": self.config.seed,
            "mode": self.config.mode,
            "frames": len(self._render_ms),
            "render_ms_p50": float(np.median(ms)),
            "render_ms_p95": float(np.percentile(ms, 95)),
            "recast_fraction": float(np.mean(self._recast)) if self._recast else 0.0,
            "stage_ms_p50": {k: float(np.median([s.get(k, 0.0) for s in self._stage_ms])) for k in self._stage_ms[-1]} if self._stage_ms else {},
            "min_clearance_m": None if math.isinf(self._min_clearance) else self._min_clearance,
            "collision_frames": int(self._collision_frames),
        }
        if self.walker is not None:
            out["arrived"] = self.walker.arrived
            out["walked_m"] = self.walker.distance
        return out
