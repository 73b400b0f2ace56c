"""The TCP wire format between a cane-side ``navaid relay`` and a backend's ``remote`` plugins.

Every message is ``type (1 byte) | flags (1 byte) | length (uint32, big-endian) | payload``.
Flag bit 0 = the payload is zstd-compressed. Types:

* ``H`` hello, both ways on connect: JSON ``{"protocol": 1, "role": "relay"|"backend",
  "provides": [...]}``.
* ``F`` frame, relay → backend: ``uint32 header length | JSON header | array bytes``. The header
  holds index, timestamp, receive_time, sent_time (relay clock, s), intrinsics, imu,
  ground_truth_pose, the non-image ``truth`` entries, and ``arrays``: a list of
  ``{"name", "dtype", "shape"}`` whose raw C-order bytes follow in that order (lossless).
* ``S`` state, backend → relay: JSON of the state record (:func:`navaid.report.state_record`)
  plus ``"sent_time"`` echoed from the frame, so the relay measures the round trip.
* ``E`` end of stream, relay → backend (the sensor ended).
"""

from __future__ import annotations

import json
import socket
import struct
import threading
from typing import Any

import numpy as np

from navaid import Frame, ImuSample, Intrinsics
from navaid.jsonable import to_jsonable

__all__ = ["PROTOCOL", "Link", "LinkClosed", "encode_frame", "decode_frame", "parse_address"]

PROTOCOL = 1
_HEAD = struct.Struct(">ccI")
_ARRAYS = ("color", "depth", "amplitude", "confidence", "points")
MAX_MESSAGE = 256 * 1024 * 1024


class LinkClosed(ConnectionError):
    """The peer closed the connection or the network failed."""


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` → (host, port); ValueError with a plain message otherwise."""
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"{text!r} is not HOST:PORT (e.g. 127.0.0.1:7450)")
    return host or "127.0.0.1", int(port)


class Link:
    """One connected TCP socket carrying framed messages; send is thread-safe."""

    def __init__(self, sock: socket.socket, compress: bool = False):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = sock
        self.compress = compress
        self._send_lock = threading.Lock()
        self._closed = False

    def send(self, kind: bytes, payload: bytes) -> None:
        flags = 0
        if self.compress and len(payload) > 4096:
            import zstandard

            payload = zstandard.ZstdCompressor(level=1).compress(payload)
            flags = 1
        try:
            with self._send_lock:
                self.sock.sendall(_HEAD.pack(kind, bytes([flags]), len(payload)) + payload)
        except OSError as exc:
            raise LinkClosed(str(exc)) from exc

    def send_json(self, kind: bytes, data: dict[str, Any]) -> None:
        self.send(kind, json.dumps(data, separators=(",", ":")).encode())

    def _read_exact(self, n: int) -> bytes:
        chunks, got = [], 0
        while got < n:
            try:
                chunk = self.sock.recv(min(n - got, 1 << 20))
            except OSError as exc:
                raise LinkClosed(str(exc)) from exc
            if not chunk:
                raise LinkClosed("the peer closed the connection")
            chunks.append(chunk)
            got += len(chunk)
        return b"".join(chunks)

    def receive(self) -> tuple[bytes, bytes]:
        """(type, payload); raises :class:`LinkClosed` when the connection ends."""
        kind, flags, length = _HEAD.unpack(self._read_exact(_HEAD.size))
        if length > MAX_MESSAGE:
            raise LinkClosed(f"message of {length} bytes is larger than the {MAX_MESSAGE}-byte limit")
        payload = self._read_exact(length)
        if flags[0] & 1:
            import zstandard

            payload = zstandard.ZstdDecompressor().decompress(payload)
        return kind, payload

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()


def encode_frame(frame: Frame, sent_time: float) -> bytes:
    """The payload of an ``F`` message."""
    arrays, blobs = [], []
    for name in _ARRAYS:
        value = getattr(frame, name)
        if value is None:
            continue
        value = np.ascontiguousarray(value)
        arrays.append({"name": name, "dtype": value.dtype.str, "shape": list(value.shape)})
        blobs.append(value.tobytes())
    truth = None
    if frame.truth is not None:
        truth = {k: to_jsonable(v) for k, v in frame.truth.items()}
    header = {
        "index": frame.index,
        "timestamp": frame.timestamp,
        "receive_time": frame.receive_time,
        "sent_time": sent_time,
        "intrinsics": frame.intrinsics.to_json(),
        "imu": [[s.timestamp, s.gyro, s.accel] for s in frame.imu],
        "ground_truth_pose": to_jsonable(frame.ground_truth_pose),
        "truth": truth,
        "arrays": arrays,
    }
    head = json.dumps(header, separators=(",", ":")).encode()
    return struct.pack(">I", len(head)) + head + b"".join(blobs)


def decode_frame(payload: bytes) -> tuple[Frame, float]:
    """(frame, sent_time) of an ``F`` payload."""
    (n,) = struct.unpack_from(">I", payload)
    header = json.loads(payload[4 : 4 + n])
    offset = 4 + n
    values: dict[str, np.ndarray] = {}
    for spec in header["arrays"]:
        dtype = np.dtype(spec["dtype"])
        count = int(np.prod(spec["shape"]))
        values[spec["name"]] = np.frombuffer(payload, dtype=dtype, count=count, offset=offset).reshape(spec["shape"]).copy()
        offset += count * dtype.itemsize
    intr = header["intrinsics"]
    intr["distortion"] = tuple(intr.get("distortion", ()))
    gt = header.get("ground_truth_pose")
    frame = Frame(
        index=header["index"],
        timestamp=header["timestamp"],
        receive_time=header["receive_time"],
        intrinsics=Intrinsics(**intr),
        imu=[ImuSample(t, tuple(g) if g else None, tuple(a) if a else None) for t, g, a in header["imu"]],
        ground_truth_pose=np.asarray(gt, dtype=np.float64) if gt is not None else None,
        truth=header.get("truth"),
        **values,
    )
    return frame, header["sent_time"]
