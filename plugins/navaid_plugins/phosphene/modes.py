"""The eight visualisation modes: state → phosphene intensities (N,) in [0, 1], quantised to the
configured levels.

:class:`ModeRenderer` holds what a mode needs across frames (the phosphene camera, the map's
neighbour table for borders, the image boxes per camera intrinsics) and dispatches on
``cfg.mode``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from navaid import Intrinsics, State

from . import image_modes
from .config import MODE_NAMES, PhospheneConfig
from .floor_modes import ceiling_lines, chess_floor
from .intensity import quantise
from .obstacle_modes import wall_obstacles
from .phosphene_map import PhospheneMap
from .scene_view import SceneView
from .virtual_camera import ImageBoxes, PhospheneCamera

__all__ = ["ModeRenderer"]

ImageMode = Callable[[SceneView, PhospheneConfig, "ImageBoxes | None"], np.ndarray]

_IMAGE_MODES: dict[str, ImageMode] = {
    "grayscale": image_modes.grayscale,
    "depth": image_modes.depth,
    "augmented-depth": image_modes.augmented_depth,
    "canny-intensity": image_modes.canny_intensity,
    "canny-depth": image_modes.canny_depth,
}


class ModeRenderer:
    """Computes the phosphene intensities of one mode for the states of a run."""

    def __init__(self, phosphenes: PhospheneMap, cfg: PhospheneConfig):
        if cfg.mode not in MODE_NAMES:
            raise ValueError(f"unknown mode {cfg.mode!r}; valid: {', '.join(MODE_NAMES)}")
        self.cfg = cfg
        self.camera = PhospheneCamera(phosphenes, cfg.focal_px, cfg.virtual_width_px)
        self.neighbours = phosphenes.neighbours()
        self._boxes: dict[Intrinsics, ImageBoxes] = {}

    def boxes(self, state: State) -> ImageBoxes | None:
        """The phosphenes' pixel boxes for this frame's intrinsics (cached), None without images."""
        frame = state.frame
        if frame.color is None and frame.depth is None and frame.amplitude is None:
            return None
        K = frame.intrinsics
        if K not in self._boxes:
            self._boxes[K] = self.camera.boxes(K)
        return self._boxes[K]

    def intensities(self, state: State) -> np.ndarray:
        """(N,) quantised intensities of the configured mode for ``state``."""
        cfg = self.cfg
        view = SceneView(state, self.camera)
        mode = cfg.mode
        if mode in _IMAGE_MODES:
            values = _IMAGE_MODES[mode](view, cfg, self.boxes(state))
        else:
            if mode == "wall-obstacles":
                values = wall_obstacles(view, cfg, self.boxes(state))
            else:
                values, floor = chess_floor(view, cfg, self.neighbours)
                if mode == "chess-floor-wall-obstacles":
                    values = np.where(floor, values, wall_obstacles(view, cfg, self.boxes(state)))
            if cfg.ceiling_lines and mode != "wall-obstacles":
                values = np.where(ceiling_lines(view, cfg), 1.0, values)
        return quantise(np.nan_to_num(values, nan=0.0), cfg.levels)
