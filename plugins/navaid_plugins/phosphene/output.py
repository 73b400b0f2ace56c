"""The ``phosphene`` output: renders each state as a simulated-prosthetic-vision image."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from navaid import Output, PluginError, State

from .config import PhospheneConfig
from .mjpeg import MjpegServer
from .modes import ModeRenderer
from .panel import ResearchPanel
from .phosphene_map import PhospheneMap, lattice_map, map_from_csv, perturbed, preset_map
from .plucker import rays_hitting_polygon
from .sinks import Mp4Video, PngFrames
from .sprites import DisplayGeometry, SpriteRenderer
from .temporal import Persistence

__all__ = ["PhospheneOutput", "build_map", "PhospheneRenderer"]


def build_map(cfg: PhospheneConfig) -> PhospheneMap:
    """The phosphene map the config asks for: CSV, else preset, else lattice; then noise and
    dropout (seeded)."""
    if cfg.map_csv:
        base = map_from_csv(cfg.map_csv, diameter_deg=cfg.diameter_deg)
    elif cfg.preset:
        base = preset_map(cfg.preset, diameter_deg=cfg.diameter_deg)
    else:
        base = lattice_map(cfg.phosphenes, cfg.fov_deg, cfg.aspect, cfg.grid, cfg.field, cfg.diameter_deg)
    if cfg.position_noise_deg > 0 or cfg.dropout > 0:
        base = perturbed(base, cfg.position_noise_deg, cfg.dropout, cfg.seed)
    return base


class PhospheneRenderer:
    """State → display image: mode intensities, persistence, sprites. Reusable without a run."""

    def __init__(self, cfg: PhospheneConfig, phosphenes: PhospheneMap | None = None, display: DisplayGeometry | None = None):
        """``phosphenes`` defaults to the config's map, ``display`` to the config's display size
        fitted to the map's field."""
        self.cfg = cfg
        self.map = phosphenes if phosphenes is not None else build_map(cfg)
        self.modes = ModeRenderer(self.map, cfg)
        self.display = display or DisplayGeometry.fitting(cfg.display_width, cfg.display_height, self.map.field_deg)
        self.sprites = SpriteRenderer(self.map, self.display, cfg.sprite_radius_sigma)
        self.persistence = Persistence(cfg.tau_on_s, cfg.tau_off_s)

    def warm_up(self) -> None:
        """Load the compiled kernels (numba) now, so the first frame is not late."""
        self.sprites.render(np.zeros(len(self.map)))
        ray = np.array([[1.0, 0.0, -1.0, 0.0, 1.0, 0.0]])  # from (0, 0, 1) down to (1, 0, 0)
        rays_hitting_polygon(ray, np.array([[0.5, -1.0], [2.0, 0.0], [0.5, 1.0]]), np.array([0.0, 0.0, 1.0, 0.0]))

    def intensities(self, state: State) -> np.ndarray:
        """(N,) displayed brightness for ``state`` (mode, quantised, then persistence)."""
        target = self.modes.intensities(state)
        if self.cfg.tau_on_s == 0 and self.cfg.tau_off_s == 0:
            return target
        return self.persistence.update(target, state.timestamp)

    def render(self, state: State) -> np.ndarray:
        """(display_height, display_width) uint8 phosphene image of ``state``."""
        return self.sprites.render(self.intensities(state))


class PhospheneOutput(Output):
    """Iconic phosphene rendering of the helmet paper (§4, §5.2, Fig. 5) in eight modes.

    Reads (``uses``), all optional: ``floor``, ``world_from_camera``, ``free_space``,
    ``obstacles``, ``walls``, ``guidance`` and the frame's ``color``/``depth``. Fallbacks: without
    pose, floor or polygon the chess floor stays black (nothing known to be walkable) and the
    ceiling lines are not drawn; without ``guidance`` the lines point along the Manhattan x axis;
    image modes (grayscale, depth, augmented-depth, canny-*) need only the sensor; without images
    they are black. File sinks write into the run folder (``phosphenes.mp4``, ``phosphenes/``,
    ``panel.mp4``, ``panel/``); with no run folder only the stream works.
    """

    name = "phosphene"
    Config = PhospheneConfig
    uses = ("floor", "world_from_camera", "free_space", "obstacles", "walls", "guidance", "color", "depth")

    def open(self) -> None:
        cfg = self.config
        self.renderer = PhospheneRenderer(cfg)
        self.renderer.warm_up()
        self._sinks: dict[str, Any] = {}
        out = self.context.out_dir
        wants = set(cfg.sinks)
        file_sinks = wants - {"stream"}
        if file_sinks and out is None:
            self.log.warning("no run folder: sinks %s are off", ", ".join(sorted(file_sinks)))
        if out is not None:
            if "png" in wants:
                self._sinks["png"] = PngFrames(out / "phosphenes")
            if "mp4" in wants:
                self._sinks["mp4"] = Mp4Video(out / "phosphenes.mp4", cfg.fps, (cfg.display_height, cfg.display_width))
            if "panel-png" in wants:
                self._sinks["panel-png"] = PngFrames(out / "panel")
            if "panel-mp4" in wants:
                self._sinks["panel-mp4"] = Mp4Video(out / "panel.mp4", cfg.fps)
        self._panel = ResearchPanel(cfg.display_height, cfg.max_range_m) if wants & {"panel-png", "panel-mp4"} else None
        self._stream = None
        if "stream" in wants:
            try:
                self._stream = MjpegServer(cfg.port, cfg.jpeg_quality, cfg.mode)
            except OSError as exc:
                raise PluginError(f"phosphene stream: cannot listen on 127.0.0.1:{cfg.port} ({exc}); set port: 0 for any free port") from exc
        if self._stream is not None:
            self.log.info("phosphene stream at %s", self._stream.url)
            self.context.report["stream_url"] = self._stream.url
        self._frames = 0
        self._render_s: list[float] = []

    @property
    def stream_url(self) -> str | None:
        return None if self._stream is None else self._stream.url

    def emit(self, state: State) -> None:
        t0 = time.perf_counter()
        image = self.renderer.render(state)
        self._render_s.append(time.perf_counter() - t0)
        index = state.frame.index
        for key in ("png", "mp4"):
            if key in self._sinks:
                self._sinks[key].write(image, index)
        if self._panel is not None:
            panel = self._panel.compose(state, image)
            for key in ("panel-png", "panel-mp4"):
                if key in self._sinks:
                    self._sinks[key].write(panel, index)
        if self._stream is not None:
            self._stream.publish(image)
        self._frames += 1

    def finish(self) -> dict[str, Any]:
        ms = 1e3 * np.asarray(self._render_s) if self._render_s else np.zeros(1)
        return {
            "mode": self.config.mode,
            "phosphenes": len(self.renderer.map),
            "frames": self._frames,
            "render_ms_p50": float(np.median(ms)),
            "render_ms_max": float(ms.max()),
            "files": {k: getattr(s, "written", 0) for k, s in self._sinks.items()},
        }

    def _close(self) -> None:
        for sink in getattr(self, "_sinks", {}).values():
            sink.close()
        if getattr(self, "_stream", None) is not None:
            self._stream.close()
