"""SwissRanger SR4000 recordings (176×144 time-of-flight frames):

* the MESA SwissRanger software's ASCII export: one text file per frame (``*.dat``), sections
  introduced by ``%`` lines — ``% Calibrated Distance`` (Z, m), ``% Calibrated xVector`` (X, m),
  ``% Calibrated yVector`` (Y, m), ``% Amplitude``, ``% Confidence map`` (144 rows × 176 columns
  each) and ``% additional data / time stamp [ms]`` (first value: ms since the sequence's first
  frame). A recording is a folder of such files (natural name order) or one file.
* binary ``.bdat`` dumps (VCU co-robotic-cane lab): 405 504 bytes = three little-endian float32
  planes Z, X, Y (m, row-major 144×176), then two uint16 planes amplitude and confidence. A
  recording is a folder of ``.bdat`` files (name order) or one file. They carry no time: a frame's
  timestamp is the number in its file name (``d1_0724`` → 724) × 1/30 s, the SR4000's usual rate
  (an assumption that keeps the gaps between dumps).

Axes are converted from MESA's (X left, Y up, Z forward) to OpenCV's (see
:mod:`navaid_plugins.sr4000.frames`); ``depth`` is Z, 0 where unmeasured: Z < 0.1 m, or a
confidence of exactly 0 (in the VCU exports those are mostly phase-wrapped returns from beyond the
5 m range, e.g. Z ≈ 0.2 m in the top rows of a corridor).
Confidence in [0, 1]: ``.bdat`` maps are 16-bit (÷ 65535); the ASCII export quantises the map to
0–7 (observed in the VCU files), so it is ÷ 7. Amplitude stays in the file's raw units.
Intrinsics: from the config, else fitted to the first frame's points.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Iterator

import numpy as np

from navaid import Frame, Intrinsics, SensorError
from navaid_plugins.sr4000 import frames as sr

__all__ = ["detect", "open_source", "Sr4000Source", "read_ascii_frame", "read_bdat_frame", "ASCII_SECTIONS"]

#: section header → key, in file order.
ASCII_SECTIONS = {
    "% Calibrated Distance": "z",
    "% Calibrated xVector": "x",
    "% Calibrated yVector": "y",
    "% Amplitude": "amplitude",
    "% Confidence map": "confidence",
    "% additional data / time stamp [ms]": "time",
}
ASCII_CONFIDENCE_MAX = 7.0
BDAT_BYTES = 3 * sr.HEIGHT * sr.WIDTH * 4 + 2 * sr.HEIGHT * sr.WIDTH * 2
BDAT_PERIOD_S = 1.0 / 30.0
#: pixels whose confidence is below this (i.e. exactly 0, "no confidence") are unmeasured.
MIN_CONFIDENCE = 1e-9
_SHAPE = (sr.HEIGHT, sr.WIDTH)


class _Corrupt(ValueError):
    """A frame file that cannot be decoded."""


def _natural_key(path: Path) -> list:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def _is_ascii_frame(path: Path) -> bool:
    try:
        with path.open("r", errors="replace") as f:
            return f.readline().strip() == "% Calibrated Distance"
    except OSError:
        return False


def _files(path: Path) -> tuple[str, list[Path]]:
    """(kind, frame files) of ``path``: kind ``ascii`` or ``bdat``; ("", []) when not SR4000."""
    if path.is_file():
        if path.suffix.lower() == ".bdat":
            return "bdat", [path]
        return ("ascii", [path]) if _is_ascii_frame(path) else ("", [])
    if not path.is_dir():
        return "", []
    bdat = sorted((p for p in path.iterdir() if p.suffix.lower() == ".bdat"), key=_natural_key)
    if bdat:
        return "bdat", bdat
    dat = sorted((p for p in path.iterdir() if p.suffix.lower() == ".dat" and p.is_file()), key=_natural_key)
    if dat and _is_ascii_frame(dat[0]):
        return "ascii", dat
    return "", []


def detect(path: Path) -> bool:
    return bool(_files(path)[0])


def read_ascii_frame(path: Path) -> dict[str, np.ndarray | float]:
    """The planes of one ASCII export file: ``x, y, z`` (MESA axes, m), ``amplitude``,
    ``confidence`` (raw 0–7) as 144×176 float arrays and ``time`` (ms)."""
    sections: dict[str, list[str]] = {}
    current: str | None = None
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("%"):
            current = ASCII_SECTIONS.get(line.strip())
            if current is None:
                raise _Corrupt(f"unknown section {line.strip()!r}")
            sections[current] = []
        elif current is not None and line.strip():
            sections[current].append(line)
    missing = [k for k in ASCII_SECTIONS.values() if k not in sections]
    if missing:
        raise _Corrupt(f"missing sections {missing}")
    out: dict[str, np.ndarray | float] = {}
    for key, lines in sections.items():
        if key == "time":
            first = lines[0].split()[0] if lines else "nan"
            out[key] = float(first)
            continue
        try:
            values = np.array(" ".join(lines).split(), dtype=np.float64)
        except ValueError as exc:
            raise _Corrupt(f"section {key}: {exc}") from None
        if values.size != sr.HEIGHT * sr.WIDTH:
            raise _Corrupt(f"section {key}: {values.size} values, expected {sr.HEIGHT}×{sr.WIDTH}")
        out[key] = values.reshape(_SHAPE)
    return out


def read_bdat_frame(path: Path) -> dict[str, np.ndarray]:
    """The planes of one ``.bdat`` dump: ``z, x, y`` (MESA axes, m, float32), ``amplitude`` and
    ``confidence`` (uint16)."""
    data = path.read_bytes()
    if len(data) != BDAT_BYTES:
        raise _Corrupt(f"{len(data)} bytes, expected {BDAT_BYTES}")
    n = sr.HEIGHT * sr.WIDTH
    planes = np.frombuffer(data, dtype="<f4", count=3 * n).reshape(3, *_SHAPE)
    maps = np.frombuffer(data, dtype="<u2", offset=3 * n * 4).reshape(2, *_SHAPE)
    return {"z": planes[0], "x": planes[1], "y": planes[2], "amplitude": maps[0], "confidence": maps[1]}


def _bdat_timestamp(path: Path, index: int) -> float:
    numbers = re.findall(r"\d+", path.stem)
    return (int(numbers[-1]) if numbers else index) * BDAT_PERIOD_S


class Sr4000Source:
    """Frames of an SR4000 ASCII-export folder or ``.bdat`` dumps, in name order."""

    provides = ("depth", "points", "amplitude", "confidence")

    def __init__(self, path: Path, config):
        self.path = path
        self.kind, self.files = _files(path)
        if not self.files:
            raise SensorError(f"{path}: no SR4000 frames (.dat ASCII export or .bdat dumps)")
        c = config.intrinsics
        self.intrinsics: Intrinsics | None = (
            Intrinsics(c.width, c.height, c.fx, c.fy, c.cx, c.cy) if c is not None else None
        )
        self.expected_frames = len(self.files)
        self.corrupt_frames = 0
        self.lost = ""

    def _decode(self, path: Path, index: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(timestamp s, OpenCV points, amplitude, confidence in [0, 1])."""
        if self.kind == "ascii":
            planes = read_ascii_frame(path)
            t = float(planes["time"]) / 1000.0
            confidence = np.clip(planes["confidence"] / ASCII_CONFIDENCE_MAX, 0.0, 1.0)
        else:
            planes = read_bdat_frame(path)
            t = _bdat_timestamp(path, index)
            confidence = planes["confidence"] / 65535.0
        points = sr.mesa_to_opencv(planes["x"], planes["y"], planes["z"])
        return t, points, planes["amplitude"], confidence

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        for n, path in enumerate(self.files):
            try:
                t, points, amplitude, confidence = self._decode(path, n)
            except (_Corrupt, OSError) as exc:
                self.corrupt_frames += 1
                self.lost = f"{self.corrupt_frames} of {len(self.files)} frame files unreadable (last: {path.name}: {exc})"
                continue
            if self.intrinsics is None:
                self.intrinsics = sr.fit_intrinsics(points) or sr.DATASHEET_INTRINSICS
            yield sr.make_frame(index, t, points, amplitude, confidence, self.intrinsics, MIN_CONFIDENCE)
            index += 1

    def close(self) -> None:
        pass


def open_source(path: Path, config) -> Sr4000Source:
    return Sr4000Source(path, config)
