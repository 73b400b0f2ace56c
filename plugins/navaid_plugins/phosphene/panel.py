"""The research panel: RGB | depth | top-view floor plan | phosphenes, side by side (Fig. 4/5).

The floor plan is a top view of the absolute frame around the camera (+x up, +y left, as on a
map whose top is the user's initial front; the camera sits at 80 % of the height, so most of the
tile lies ahead): the free-space polygon in green, obstacle footprints
in blue, the camera's trajectory in white and the camera as a red dot with its viewing direction.
"""

from __future__ import annotations

import cv2
import numpy as np

from navaid import State

__all__ = ["ResearchPanel"]

_LABEL = dict(fontFace=cv2.FONT_HERSHEY_SIMPLEX, fontScale=0.45, thickness=1, lineType=cv2.LINE_AA)


class ResearchPanel:
    """Composes panel images of height ``size`` px; the floor plan's side spans ``plan_span_m``."""

    def __init__(self, size: int, max_range_m: float, plan_span_m: float = 10.0):
        self.size = size
        self.max_range_m = max_range_m
        self.plan_span_m = plan_span_m
        self.trajectory: list[np.ndarray] = []

    def compose(self, state: State, phosphenes: np.ndarray) -> np.ndarray:
        """(size, W, 3) uint8 RGB panel for ``state`` and its rendered phosphene image."""
        if state.world_from_camera is not None:
            self.trajectory.append(state.world_from_camera[:3, 3].copy())
        tiles = [
            self._labelled(self._color(state), "RGB"),
            self._labelled(self._depth(state), "depth"),
            self._labelled(self._plan(state), "floor plan"),
            self._labelled(self._fit(np.repeat(phosphenes[:, :, None], 3, axis=2)), "phosphenes"),
        ]
        return np.concatenate(tiles, axis=1)

    def _fit(self, image: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        width = max(1, int(round(w * self.size / h)))
        return cv2.resize(image, (width, self.size), interpolation=cv2.INTER_AREA if h > self.size else cv2.INTER_NEAREST)

    def _blank(self) -> np.ndarray:
        return np.zeros((self.size, self.size, 3), np.uint8)

    def _labelled(self, tile: np.ndarray, text: str) -> np.ndarray:
        tile = np.ascontiguousarray(tile)
        cv2.putText(tile, text, (6, 16), color=(255, 255, 0), **_LABEL)
        return tile

    def _color(self, state: State) -> np.ndarray:
        frame = state.frame
        if frame.color is not None:
            return self._fit(frame.color)
        gray = frame.gray
        if gray is not None:
            g = (gray * 255).astype(np.uint8)
            return self._fit(np.repeat(g[:, :, None], 3, axis=2))
        return self._blank()

    def _depth(self, state: State) -> np.ndarray:
        depth = state.frame.depth
        if depth is None:
            return self._blank()
        scaled = np.clip(depth / self.max_range_m, 0, 1)
        colour = cv2.applyColorMap((scaled * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[:, :, ::-1].copy()
        colour[depth <= 0] = 0
        return self._fit(colour)

    def _plan(self, state: State) -> np.ndarray:
        tile = self._blank()
        T = state.world_from_camera
        if T is None:
            cv2.putText(tile, "no pose", (6, 40), color=(200, 200, 200), **_LABEL)
            return tile
        centre = T[:3, 3]
        scale = self.size / self.plan_span_m

        def px(xy: np.ndarray) -> np.ndarray:
            xy = np.atleast_2d(xy)
            col = self.size / 2.0 - (xy[:, 1] - centre[1]) * scale  # +y (left) to the left
            row = 0.8 * self.size - (xy[:, 0] - centre[0]) * scale  # +x up
            return np.column_stack([col, row]).round().astype(np.int32)

        if state.free_space is not None and len(state.free_space.polygon_abs) >= 3:
            poly = px(np.asarray(state.free_space.polygon_abs)[:, :2])
            fill = tile.copy()
            cv2.fillPoly(fill, [poly], (0, 200, 0))
            tile = cv2.addWeighted(fill, 0.6, tile, 0.4, 0)
            cv2.polylines(tile, [poly], True, (0, 255, 0), 1, cv2.LINE_AA)
        for ob in state.obstacles or ():
            cv2.fillPoly(tile, [px(np.asarray(ob.footprint_abs)[:, :2])], (60, 90, 255))
        if len(self.trajectory) >= 2:
            cv2.polylines(tile, [px(np.array(self.trajectory)[:, :2])], False, (255, 255, 255), 1, cv2.LINE_AA)
        here = px(centre[:2])[0]
        view = T[:3, 2]  # camera z axis in the absolute frame
        ahead = px(centre[:2] + 0.8 * view[:2] / max(np.linalg.norm(view[:2]), 1e-9))[0]
        cv2.arrowedLine(tile, tuple(int(v) for v in here), tuple(int(v) for v in ahead), (255, 60, 60), 2, cv2.LINE_AA, tipLength=0.3)
        cv2.circle(tile, tuple(int(v) for v in here), 4, (255, 0, 0), -1, cv2.LINE_AA)
        return tile
