"""ctypes binding of libMesaSR, MESA Imaging's SwissRanger driver library (C API).

Signatures from MESA's ``libMesaSR.h`` and ``definesSR.h`` (MESA Imaging SA, 2008; the copies
read were those in the GitHub repository Bediko/grapra1, commit 3afb91ae):

    int SR_OpenUSB(SRCAM* srCam, unsigned int serialNumber);   // >0: cameras opened
    int SR_OpenETH(SRCAM* srCam, const char* addr);            // >0: cameras opened
    int SR_Close(SRCAM srCam);                                 // <0: error
    int SR_SetMode(SRCAM srCam, int mode);                     // ored AcquireMode
    int SR_Acquire(SRCAM srCam);                               // bytes transferred, <0: error
    unsigned int SR_GetRows(SRCAM srCam);
    unsigned int SR_GetCols(SRCAM srCam);
    int SR_GetImageList(SRCAM srCam, ImgEntry** imgEntryArray); // number of images
    void* SR_GetImage(SRCAM srCam, unsigned char idx);
    int SR_CoordTrfFlt(SRCAM srCam, float* x, float* y, float* z,
                       int pitchX, int pitchY, int pitchZ);    // metres; pitch in bytes
    int SR_SetModulationFrequency(SRCAM srCam, enum ModulationFrq modFrq);  // <0: failed
    int SR_SetIntegrationTime(SRCAM srCam, unsigned char intTime);  // SR4k: 0.3 ms + n·0.1 ms

``SRCAM`` is an opaque pointer; ``ImgEntry`` is ``{enum ImgType; enum DataType; void* data;
WORD width; WORD height}`` packed to 4 bytes. Images of type ``IT_DISTANCE`` (0),
``IT_AMPLITUDE`` (1) and ``IT_CONF_MAP`` (8, only with ``AM_CONF_MAP``) are ``DT_USHORT``; the
confidence map's 0xffff is the highest confidence.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

import numpy as np

from navaid import SensorError

__all__ = ["MesaSR", "MODULATION_MHZ", "AM_COR_FIX_PTRN", "AM_CONV_GRAY", "AM_CONF_MAP", "AM_DENOISE_ANF",
           "IT_DISTANCE", "IT_AMPLITUDE", "IT_CONF_MAP", "integration_code"]

#: ``enum ModulationFrq`` values of the frequencies the SR4000 supports (MHz → enum).
MODULATION_MHZ: dict[float, int] = {30.0: 1, 29.0: 8, 31.0: 9, 15.0: 6, 14.5: 10, 15.5: 11}
AM_COR_FIX_PTRN, AM_CONV_GRAY, AM_CONF_MAP, AM_DENOISE_ANF = 0x01, 0x10, 0x0100, 0x0800
IT_DISTANCE, IT_AMPLITUDE, IT_CONF_MAP = 0, 1, 8
DT_USHORT = 3
#: library names tried when none is configured (MESA's Linux package installs libmesasr.so).
LIBRARY_NAMES = ("libmesasr.so", "libmesasr.so.1", "libMesaSR.so")


class ImgEntry(ctypes.Structure):
    _pack_ = 4
    _fields_ = [
        ("imgType", ctypes.c_int),
        ("dataType", ctypes.c_int),
        ("data", ctypes.c_void_p),
        ("width", ctypes.c_uint16),
        ("height", ctypes.c_uint16),
    ]


def integration_code(ms: float) -> int:
    """SR4000 integration-time register value n for ``ms`` milliseconds (0.3 ms + n·0.1 ms)."""
    return int(round((ms - 0.3) / 0.1))


def _load(library: str | None) -> ctypes.CDLL:
    names = [library] if library else [*LIBRARY_NAMES, ctypes.util.find_library("mesasr")]
    errors = []
    for name in [n for n in names if n]:
        try:
            return ctypes.CDLL(os.path.expanduser(name))
        except OSError as exc:
            errors.append(f"{name}: {exc}")
    raise SensorError(
        "libmesasr (MESA Imaging's SwissRanger driver library) is not installed or not found "
        f"({'; '.join(errors) or 'no candidate name'}); install MESA's libmesasr or give `library:` its path"
    )


def _bind(lib: ctypes.CDLL) -> None:
    cam, p_cam = ctypes.c_void_p, ctypes.POINTER(ctypes.c_void_p)
    f32 = ctypes.POINTER(ctypes.c_float)
    sig = {
        "SR_OpenUSB": (ctypes.c_int, [p_cam, ctypes.c_uint]),
        "SR_OpenETH": (ctypes.c_int, [p_cam, ctypes.c_char_p]),
        "SR_Close": (ctypes.c_int, [cam]),
        "SR_SetMode": (ctypes.c_int, [cam, ctypes.c_int]),
        "SR_Acquire": (ctypes.c_int, [cam]),
        "SR_GetRows": (ctypes.c_uint, [cam]),
        "SR_GetCols": (ctypes.c_uint, [cam]),
        "SR_GetImageList": (ctypes.c_int, [cam, ctypes.POINTER(ctypes.POINTER(ImgEntry))]),
        "SR_GetImage": (ctypes.c_void_p, [cam, ctypes.c_ubyte]),
        "SR_CoordTrfFlt": (ctypes.c_int, [cam, f32, f32, f32, ctypes.c_int, ctypes.c_int, ctypes.c_int]),
        "SR_SetModulationFrequency": (ctypes.c_int, [cam, ctypes.c_int]),
        "SR_SetIntegrationTime": (ctypes.c_int, [cam, ctypes.c_ubyte]),
    }
    for name, (restype, argtypes) in sig.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            raise SensorError(f"{lib._name} is not libmesasr: it lacks {name}") from None
        fn.restype, fn.argtypes = restype, argtypes


class MesaSR:
    """One SwissRanger camera opened through libMesaSR. Methods raise :class:`SensorError` on a
    negative status; ``label`` (the connection) names the camera in messages."""

    def __init__(self, library: str | None, label: str):
        self.lib = _load(library)
        _bind(self.lib)
        self.label = label
        self.cam = ctypes.c_void_p()

    def _check(self, status: int, what: str) -> int:
        if status < 0:
            raise SensorError(f"SR4000 {self.label}: {what} failed (libmesasr status {status})")
        return status

    def open_usb(self, serial: int) -> None:
        if self.lib.SR_OpenUSB(ctypes.byref(self.cam), serial) <= 0 or not self.cam.value:
            which = f"serial 0x{serial:08x}" if serial else "any serial"
            raise SensorError(f"no SR4000 found on USB ({which})")

    def open_eth(self, address: str) -> None:
        if self.lib.SR_OpenETH(ctypes.byref(self.cam), address.encode()) <= 0 or not self.cam.value:
            raise SensorError(f"no SR4000 answers at {address} (Ethernet)")

    def set_mode(self, mode: int) -> None:
        self._check(self.lib.SR_SetMode(self.cam, mode), f"SR_SetMode(0x{mode:x})")

    def set_modulation_frequency(self, mhz: float) -> None:
        self._check(self.lib.SR_SetModulationFrequency(self.cam, MODULATION_MHZ[mhz]), f"SR_SetModulationFrequency({mhz:g} MHz)")

    def set_integration_time(self, code: int) -> None:
        self._check(self.lib.SR_SetIntegrationTime(self.cam, code), f"SR_SetIntegrationTime({code})")

    def shape(self) -> tuple[int, int]:
        return int(self.lib.SR_GetRows(self.cam)), int(self.lib.SR_GetCols(self.cam))

    def acquire(self) -> None:
        self._check(self.lib.SR_Acquire(self.cam), "SR_Acquire (camera unplugged or unreachable?)")

    def image_types(self) -> dict[int, int]:
        """{ImgType: index for SR_GetImage} of the current image list."""
        entries = ctypes.POINTER(ImgEntry)()
        n = self._check(self.lib.SR_GetImageList(self.cam, ctypes.byref(entries)), "SR_GetImageList")
        return {entries[i].imgType: i for i in range(n) if entries[i].dataType == DT_USHORT}

    def image_u16(self, index: int, shape: tuple[int, int]) -> np.ndarray:
        """A copy of image ``index`` (uint16, rows × cols)."""
        ptr = self.lib.SR_GetImage(self.cam, index)
        if not ptr:
            raise SensorError(f"SR4000 {self.label}: SR_GetImage({index}) returned NULL")
        buf = (ctypes.c_uint16 * (shape[0] * shape[1])).from_address(ptr)
        return np.frombuffer(buf, dtype=np.uint16).reshape(shape).copy()

    def coordinates(self, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """MESA-frame X, Y, Z planes (float32 m) of the last acquired frame (SR_CoordTrfFlt)."""
        x, y, z = (np.empty(shape, dtype=np.float32) for _ in range(3))
        ptr = ctypes.POINTER(ctypes.c_float)
        f = 4  # pitch: bytes from one value to the next
        self._check(
            self.lib.SR_CoordTrfFlt(self.cam, x.ctypes.data_as(ptr), y.ctypes.data_as(ptr), z.ctypes.data_as(ptr), f, f, f),
            "SR_CoordTrfFlt",
        )
        return x, y, z

    def close(self) -> None:
        if self.cam.value:
            self.lib.SR_Close(self.cam)
            self.cam = ctypes.c_void_p()
