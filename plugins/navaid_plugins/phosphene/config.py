"""Configuration of the ``phosphene`` output (a pydantic model; every field documented)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from navaid import PluginConfig

from .phosphene_map import PRESETS

__all__ = ["PhospheneConfig", "MODE_NAMES", "SINK_NAMES"]

#: the visualisation modes (helmet paper §4; RASPV's modes).
MODE_NAMES = (
    "chess-floor",
    "wall-obstacles",
    "chess-floor-wall-obstacles",
    "grayscale",
    "depth",
    "augmented-depth",
    "canny-intensity",
    "canny-depth",
)

#: where rendered frames go.
SINK_NAMES = ("png", "mp4", "panel-png", "panel-mp4", "stream")


class PhospheneConfig(PluginConfig):
    mode: Literal[MODE_NAMES] = Field(  # type: ignore[valid-type]
        "chess-floor",
        description="visualisation mode: chess-floor (free-space polygon as a chess floor + ceiling "
        "lines), wall-obstacles (walls and obstacles lit by distance), chess-floor-wall-obstacles "
        "(both), grayscale (downsampled intensity), depth (nearer = brighter), augmented-depth "
        "(depth without the floor), canny-intensity, canny-depth (edges)",
    )
    # --- the phosphene map -------------------------------------------------------------------
    preset: Literal[tuple(PRESETS)] | None = Field(  # type: ignore[valid-type]
        None,
        description="phosphene map preset (argus-ii: 60 = 6×10; array-240; subretinal-1500 over 11°; "
        "paper-484; paper-1862), overriding the grid fields below; null (default) to use them "
        "(their defaults give the paper's 1862 map)",
    )
    map_csv: str | None = Field(
        None,
        description="patient-specific map: CSV with columns x_deg,y_deg[,diameter_deg] (degrees, x right, "
        "y up); overrides preset and grid fields",
    )
    phosphenes: int = Field(1862, ge=1, le=100000, description="target phosphene count N_p of the lattice map (count, 1..100000; paper: 484, 1862)")
    grid: Literal["rect", "hex"] = Field("rect", description="lattice of the map: rect or hex")
    field: Literal["rect", "circle"] = Field("rect", description="shape of the field: rect or circle (ellipse)")
    fov_deg: float = Field(40.0, gt=0, le=180, description="horizontal extent of the map's field (degrees, 0..180)")
    aspect: float = Field(4.0 / 3.0, gt=0, le=10, description="field width / height (ratio, 0..10)")
    diameter_deg: float | None = Field(
        None, gt=0, le=30, description="phosphene Gaussian FWHM (degrees, 0..30); default: the map's spacing"
    )
    position_noise_deg: float = Field(0.0, ge=0, le=10, description="σ of per-phosphene position noise (degrees, 0..10)")
    dropout: float = Field(0.0, ge=0, lt=1, description="fraction of phosphenes dropped (0..1)")
    seed: int = Field(0, ge=0, description="seed of the noise and dropout (integer ≥ 0)")
    levels: int = Field(
        3,
        ge=2,
        le=256,
        description="intensity levels including off (2..256; paper: 3 = black/gray/white, RASPV: 7); "
        "with 2 (one lit level) chess-floor draws the polygon's borders instead of gray squares",
    )
    # --- the virtual phosphene camera ----------------------------------------------------------
    focal_px: float = Field(525.0, gt=0, le=10000, description="focal length of the virtual phosphene camera (px, paper: 525, 400, 200)")
    virtual_width_px: float = Field(640.0, gt=0, le=10000, description="virtual image width the map's field spans (px)")
    # --- chess floor and ceiling ---------------------------------------------------------------
    tile_m: float = Field(0.5, gt=0, le=10, description="chess tile size on the floor (m, 0..10; RASPV 0.5)")
    gray_level: float = Field(0.5, gt=0, lt=1, description="intensity of the gray squares (0..1; white = 1)")
    ceiling_lines: bool = Field(True, description="draw the two ceiling lines towards the heading's vanishing point")
    ceiling_height_m: float = Field(2.6, gt=0, le=20, description="height of the ceiling lines above the floor (m)")
    corridor_width_m: float = Field(1.2, gt=0, le=20, description="distance between the two ceiling lines (m)")
    # --- distance-based modes ------------------------------------------------------------------
    min_range_m: float = Field(0.4, ge=0, le=20, description="distance mapped to full brightness (m)")
    max_range_m: float = Field(4.0, gt=0, le=50, description="distance beyond which nothing is lit (m)")
    floor_tolerance_m: float = Field(0.08, gt=0, le=1, description="points this close to the floor plane count as floor (m)")
    canny_low: float = Field(50.0, ge=0, le=1000, description="Canny hysteresis low threshold (8-bit gray levels)")
    canny_high: float = Field(150.0, ge=0, le=1000, description="Canny hysteresis high threshold (8-bit gray levels)")
    # --- temporal ------------------------------------------------------------------------------
    tau_on_s: float = Field(0.0, ge=0, le=60, description="persistence time constant while a phosphene brightens (s; 0 = instant)")
    tau_off_s: float = Field(0.0, ge=0, le=60, description="fading time constant while a phosphene dims (s; 0 = instant)")
    # --- display and sinks ---------------------------------------------------------------------
    display_width: int = Field(480, ge=16, le=4096, description="display image width (px)")
    display_height: int = Field(480, ge=16, le=4096, description="display image height (px)")
    sprite_radius_sigma: float = Field(3.0, ge=1, le=8, description="phosphene sprite extent (± σ)")
    sinks: list[Literal[SINK_NAMES]] = Field(  # type: ignore[valid-type]
        default_factory=lambda: ["mp4"],
        description="outputs, any of png (phosphenes/NNNNNN.png), mp4 (phosphenes.mp4), panel-png, "
        "panel-mp4 (RGB | depth | floor plan | phosphenes), stream (live MJPEG on 127.0.0.1)",
    )
    fps: float = Field(30.0, gt=0, le=240, description="frame rate written into the MP4 files (frames/s)")
    port: int = Field(8765, ge=0, le=65535, description="MJPEG stream port on 127.0.0.1 (0 = any free port)")
    jpeg_quality: int = Field(85, ge=10, le=100, description="JPEG quality of the stream (10..100)")

    @model_validator(mode="after")
    def _ranges(self) -> "PhospheneConfig":
        if self.max_range_m <= self.min_range_m:
            raise ValueError("max_range_m must exceed min_range_m")
        if self.canny_high < self.canny_low:
            raise ValueError("canny_high must be ≥ canny_low")
        return self
