"""Sensor plugin ``sr4000``: a live MESA SwissRanger SR4000 time-of-flight camera through
libMesaSR's C API (ctypes, see :mod:`.mesasr`).

Per frame: ``SR_Acquire``, then ``SR_CoordTrfFlt`` for X/Y/Z (m) and ``SR_GetImage`` for the
amplitude and confidence map. Into the :class:`~navaid.Frame`: ``points`` (H×W×3, OpenCV axes,
see :mod:`.frames`), ``depth`` = their z (the range along the optical axis), ``amplitude`` (raw
16-bit units, ``AM_CONV_GRAY`` applied), ``confidence`` = map / 65535 in [0, 1]; pixels below
``min_confidence`` or nearer than 0.1 m get depth 0. 176×144 on an SR4000. Acquisition mode:
MESA's recommended SR4000 mode (``AM_COR_FIX_PTRN | AM_CONV_GRAY | AM_DENOISE_ANF``) plus
``AM_CONF_MAP``. ``timestamp``: host clock (s, Unix) half-way through ``SR_Acquire`` (the C API
gives no device time). Without libmesasr, no camera, or a failing acquisition (unplugged):
:class:`~navaid.SensorError` naming the library or the connection.
"""

from __future__ import annotations

import time
from typing import Literal

from pydantic import Field, field_validator, model_validator

from navaid import Frame, PluginConfig, Sensor, SensorError, hookimpl

from . import frames
from .mesasr import AM_CONF_MAP, AM_CONV_GRAY, AM_COR_FIX_PTRN, AM_DENOISE_ANF, IT_AMPLITUDE, IT_CONF_MAP, MODULATION_MHZ, MesaSR, integration_code

__all__ = ["SR4000Sensor", "SR4000Config"]

ACQUIRE_MODE = AM_COR_FIX_PTRN | AM_CONV_GRAY | AM_DENOISE_ANF | AM_CONF_MAP


class SR4000Config(PluginConfig):
    connection: Literal["usb", "eth"] = Field("usb", description="how the camera is attached: usb or eth (Ethernet)")
    address: str | None = Field(None, description="the camera's IPv4 address (required for eth), e.g. 192.168.1.42")
    serial: int = Field(0, ge=0, le=0xFFFFFFFF, description="USB: the last 8 hex digits of the serial number (0: the first camera found)")
    modulation_mhz: float = Field(
        30.0,
        description="LED modulation frequency (MHz), one of 29, 30, 31 (5 m range) or 14.5, 15, 15.5 (10 m range)",
    )
    integration_ms: float = Field(
        3.3, ge=0.3, le=25.8, description="integration time (ms, 0.3–25.8 in 0.1 ms steps)"
    )
    min_confidence: float = Field(
        0.0, ge=0.0, le=1.0, description="pixels whose confidence (0–1) is below this get depth 0"
    )
    library: str | None = Field(
        None, description="path or name of libmesasr; default: libmesasr.so from the loader's search path"
    )

    @field_validator("modulation_mhz")
    @classmethod
    def _supported(cls, v: float) -> float:
        if v not in MODULATION_MHZ:
            raise ValueError(f"the SR4000 supports {', '.join(f'{f:g}' for f in sorted(MODULATION_MHZ))} MHz, not {v:g}")
        return v

    @model_validator(mode="after")
    def _eth_needs_address(self):
        if self.connection == "eth" and not self.address:
            raise ValueError("connection eth needs `address:` (the camera's IP address)")
        return self


class SR4000Sensor(Sensor):
    """MESA SwissRanger SR4000 time-of-flight camera (libMesaSR through ctypes)."""

    name = "sr4000"
    Config = SR4000Config
    provides = ("depth", "points", "amplitude", "confidence")
    live = True

    def __init__(self, config=None, context=None):
        super().__init__(config, context)
        c = self.config
        self.label = f"eth {c.address}" if c.connection == "eth" else "usb"
        self._camera: MesaSR | None = None
        self._shape = (frames.HEIGHT, frames.WIDTH)
        self._types: dict[int, int] = {}
        self._intrinsics = None
        self._frames = 0

    def open(self) -> None:
        c = self.config
        camera = MesaSR(c.library, self.label)
        if c.connection == "eth":
            camera.open_eth(c.address)
        else:
            camera.open_usb(c.serial)
        self._camera = camera
        camera.set_mode(ACQUIRE_MODE)
        camera.set_modulation_frequency(c.modulation_mhz)
        camera.set_integration_time(integration_code(c.integration_ms))
        self._shape = camera.shape()

    def read(self) -> Frame | None:
        camera = self._camera
        t0 = time.time()
        camera.acquire()
        t1 = time.time()
        if not self._types:
            self._types = camera.image_types()
            missing = [n for n, t in (("amplitude", IT_AMPLITUDE), ("confidence map", IT_CONF_MAP)) if t not in self._types]
            if missing:
                raise SensorError(f"SR4000 {self.label} delivers no {' and no '.join(missing)} image")
        x, y, z = camera.coordinates(self._shape)
        points = frames.mesa_to_opencv(x, y, z)
        amplitude = camera.image_u16(self._types[IT_AMPLITUDE], self._shape)
        confidence = camera.image_u16(self._types[IT_CONF_MAP], self._shape) / 65535.0
        if self._intrinsics is None:
            self._intrinsics = frames.fit_intrinsics(points) or frames.DATASHEET_INTRINSICS
        frame = frames.make_frame(
            self._frames, (t0 + t1) / 2, points, amplitude, confidence, self._intrinsics, self.config.min_confidence
        )
        self._frames += 1
        return frame

    def stats(self) -> dict:
        return {
            "connection": self.label,
            "modulation_mhz": self.config.modulation_mhz,
            "integration_ms": self.config.integration_ms,
            "intrinsics": self._intrinsics.to_json() if self._intrinsics else None,
        }

    def _close(self) -> None:
        if self._camera is not None:
            self._camera.close()


@hookimpl
def navaid_register_plugins(register):
    register(SR4000Sensor)
