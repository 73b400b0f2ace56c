"""The navaid ↔ cane serial protocol, version 1 (specified in ``docs/cane-protocol.md``).

Frame layout (all multi-byte fields little-endian)::

    0xA5 | version | length | type | seq | payload (length bytes) | CRC-16 (2 bytes)

``version`` is :data:`PROTOCOL_VERSION`; ``length`` the payload size (0–:data:`MAX_PAYLOAD`);
``seq`` a per-direction counter that wraps at 256; the CRC is CRC-16/CCITT-FALSE (poly 0x1021,
init 0xFFFF, not reflected, xorout 0; check value of ``b"123456789"`` is 0x29B1) over
``version, length, type, seq, payload``, sent little-endian.

Host → cane commands: :class:`Heartbeat`, :class:`Clutch`, :class:`MotorTarget`, :class:`Mode`.
Cane → host telemetry: :class:`Telemetry` (encoder, gyro, accelerometer, clutch, mode, faults)
and :class:`KeypadEvent`. :class:`StreamDecoder` turns a byte stream into frames, resynchronising
after garbage and counting CRC errors and malformed frames; :func:`parse_message` turns a frame
into a message, rejecting unknown types and wrong payload sizes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field, fields
from enum import IntEnum, IntFlag
from typing import ClassVar, Iterator

__all__ = [
    "START",
    "PROTOCOL_VERSION",
    "MAX_PAYLOAD",
    "crc16_ccitt_false",
    "MsgType",
    "ModeCode",
    "ModeReason",
    "MotorKind",
    "Key",
    "Fault",
    "Heartbeat",
    "Clutch",
    "MotorTarget",
    "Mode",
    "Telemetry",
    "KeypadEvent",
    "Message",
    "RawFrame",
    "encode_frame",
    "encode",
    "parse_message",
    "MalformedMessage",
    "StreamDecoder",
    "SequenceCounter",
]

START = 0xA5
PROTOCOL_VERSION = 1
MAX_PAYLOAD = 64
HEADER_SIZE = 5  # start, version, length, type, seq
OVERHEAD = HEADER_SIZE + 2  # + CRC


def crc16_ccitt_false(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0x0000.

    ``crc16_ccitt_false(b"123456789") == 0x29B1``.
    """
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


class MsgType(IntEnum):
    """Message type codes: 0x01–0x7F host → cane, 0x81–0xFF cane → host."""

    HEARTBEAT = 0x01
    CLUTCH = 0x02
    MOTOR_TARGET = 0x03
    MODE = 0x04
    TELEMETRY = 0x81
    KEYPAD = 0x82


class ModeCode(IntEnum):
    PASSIVE = 0
    ACTIVE = 1


class ModeReason(IntEnum):
    """Why the host chose a mode (carried by :class:`Mode`, for the firmware's log)."""

    STARTUP = 0
    GUIDANCE = 1  # guidance present and fresh, intent compliant → active
    NO_GUIDANCE = 2
    STALE_GUIDANCE = 3
    SLIP = 4  # human intent: |S| above threshold
    COMPLIANT = 5  # motion compliant again after the debounce
    KEYPAD = 6
    LINK_FAULT = 7  # serial error or telemetry timeout
    EXCEPTION = 8
    FIRMWARE_FAULT = 9
    SHUTDOWN = 10
    STEEP = 11  # cane nearly vertical (cos θ < 0.1): the tip cannot steer the yaw


class MotorKind(IntEnum):
    """What a :class:`MotorTarget` value means."""

    ANGLE = 0  # absolute motor-shaft angle, encoder counts
    RATE = 1  # motor-shaft rate, milliradians per second


class Key(IntEnum):
    """Keypad keys on the grip."""

    ACTIVE = 1  # force active mode
    PASSIVE = 2  # force passive (white-cane) mode
    AUTO = 3  # back to automatic mode selection (human-intent detection)


class Fault(IntFlag):
    """Fault flags in :class:`Telemetry` (bit set = fault present)."""

    NONE = 0
    WATCHDOG = 0x01  # heartbeats stopped; clutch released by the firmware
    MOTOR = 0x02  # motor driver fault / over-current
    ENCODER = 0x04
    IMU = 0x08
    RX_ERRORS = 0x10  # the firmware dropped corrupt frames since the last telemetry
    POWER = 0x20  # supply under-voltage


class MalformedMessage(ValueError):
    """A frame with a valid CRC whose type is unknown or whose payload has the wrong size."""


@dataclass(frozen=True)
class Message:
    """Base of the typed messages; subclasses define ``TYPE`` and ``FORMAT`` (struct)."""

    TYPE: ClassVar[MsgType]
    FORMAT: ClassVar[str]

    def pack(self) -> bytes:
        return struct.pack(self.FORMAT, *self._fields())

    def _fields(self) -> tuple:
        return tuple(getattr(self, f.name) for f in fields(self))

    @classmethod
    def unpack(cls, payload: bytes) -> "Message":
        if len(payload) != struct.calcsize(cls.FORMAT):
            raise MalformedMessage(
                f"{cls.TYPE.name} payload is {len(payload)} bytes, expected {struct.calcsize(cls.FORMAT)}"
            )
        return cls(*struct.unpack(cls.FORMAT, payload))


@dataclass(frozen=True)
class Heartbeat(Message):
    """Host is alive. ``host_time_ms``: host monotonic clock, ms, modulo 2³²."""

    TYPE: ClassVar[MsgType] = MsgType.HEARTBEAT
    FORMAT: ClassVar[str] = "<I"
    host_time_ms: int


@dataclass(frozen=True)
class Clutch(Message):
    """Engage (1) or disengage (0) the electromagnetic clutch."""

    TYPE: ClassVar[MsgType] = MsgType.CLUTCH
    FORMAT: ClassVar[str] = "<B"
    engage: int


@dataclass(frozen=True)
class MotorTarget(Message):
    """Motor set-point: ``kind`` :class:`MotorKind`; ``value`` encoder counts (ANGLE) or mrad/s
    of the motor shaft (RATE)."""

    TYPE: ClassVar[MsgType] = MsgType.MOTOR_TARGET
    FORMAT: ClassVar[str] = "<Bi"
    kind: int
    value: int


@dataclass(frozen=True)
class Mode(Message):
    """The host's mode (:class:`ModeCode`) and why (:class:`ModeReason`). PASSIVE also makes the
    firmware release the clutch and stop the motor."""

    TYPE: ClassVar[MsgType] = MsgType.MODE
    FORMAT: ClassVar[str] = "<BB"
    mode: int
    reason: int


@dataclass(frozen=True)
class Telemetry(Message):
    """One synchronous sample of the cane, sent every 10 ms.

    ``time_us`` firmware clock (µs, modulo 2³²); ``encoder`` motor-shaft encoder count (signed,
    quadrature counts); ``gyro_*`` body-frame angular rate (mrad/s); ``accel_*`` body-frame
    specific force (mm/s²); ``clutch`` 1 engaged; ``mode`` the firmware's mode (:class:`ModeCode`);
    ``faults`` :class:`Fault` flags; ``ack_seq`` sequence number of the last host frame accepted.
    Body frame: x along the shaft toward the tip, y to the left, z completing a right-handed frame
    (upward when the cane is level).
    """

    TYPE: ClassVar[MsgType] = MsgType.TELEMETRY
    FORMAT: ClassVar[str] = "<Iihhhhhh BBBB"
    time_us: int
    encoder: int
    gyro_x: int
    gyro_y: int
    gyro_z: int
    accel_x: int
    accel_y: int
    accel_z: int
    clutch: int
    mode: int
    faults: int
    ack_seq: int

    @property
    def gyro_rad_s(self) -> tuple[float, float, float]:
        return (self.gyro_x * 1e-3, self.gyro_y * 1e-3, self.gyro_z * 1e-3)

    @property
    def accel_m_s2(self) -> tuple[float, float, float]:
        return (self.accel_x * 1e-3, self.accel_y * 1e-3, self.accel_z * 1e-3)


@dataclass(frozen=True)
class KeypadEvent(Message):
    """A key press on the grip: ``key`` :class:`Key`, ``pressed`` 1 press / 0 release."""

    TYPE: ClassVar[MsgType] = MsgType.KEYPAD
    FORMAT: ClassVar[str] = "<BB"
    key: int
    pressed: int


MESSAGE_TYPES: dict[int, type[Message]] = {
    cls.TYPE: cls for cls in (Heartbeat, Clutch, MotorTarget, Mode, Telemetry, KeypadEvent)
}


@dataclass(frozen=True)
class RawFrame:
    """A frame whose CRC checked: ``type`` code, ``seq`` number and ``payload`` bytes."""

    type: int
    seq: int
    payload: bytes


def encode_frame(msg_type: int, seq: int, payload: bytes) -> bytes:
    """The bytes of one frame."""
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((PROTOCOL_VERSION, len(payload), msg_type & 0xFF, seq & 0xFF)) + payload
    return bytes((START,)) + body + struct.pack("<H", crc16_ccitt_false(body))


def encode(message: Message, seq: int) -> bytes:
    """The frame carrying ``message`` with sequence number ``seq``."""
    return encode_frame(message.TYPE, seq, message.pack())


def parse_message(frame: RawFrame) -> Message:
    """The typed message of a CRC-checked frame; :class:`MalformedMessage` if it is not one."""
    cls = MESSAGE_TYPES.get(frame.type)
    if cls is None:
        raise MalformedMessage(f"unknown message type 0x{frame.type:02X}")
    return cls.unpack(frame.payload)


@dataclass
class SequenceCounter:
    """Sender side: the next sequence number. Receiver side: counts frames lost (gaps)."""

    next_seq: int = 0
    last_received: int | None = None
    lost: int = 0

    def take(self) -> int:
        seq = self.next_seq
        self.next_seq = (seq + 1) & 0xFF
        return seq

    def received(self, seq: int) -> None:
        if self.last_received is not None:
            self.lost += (seq - self.last_received - 1) & 0xFF
        self.last_received = seq


@dataclass
class StreamDecoder:
    """Splits a byte stream into CRC-checked frames.

    Feed bytes with :meth:`feed`; it yields :class:`RawFrame` objects. A frame with a bad CRC
    counts in ``crc_errors``; a header with an unknown version or a length above
    :data:`MAX_PAYLOAD` counts in ``malformed``. In both cases the decoder drops only the start
    byte and searches for the next one, so a valid frame hidden behind a false start is still
    found. ``discarded_bytes`` counts bytes that were not part of a valid frame.
    """

    crc_errors: int = 0
    malformed: int = 0
    frames: int = 0
    discarded_bytes: int = 0
    _buf: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> Iterator[RawFrame]:
        buf = self._buf
        buf += data
        while True:
            start = buf.find(START)
            if start < 0:
                self.discarded_bytes += len(buf)
                buf.clear()
                return
            if start:
                self.discarded_bytes += start
                del buf[:start]
            if len(buf) < HEADER_SIZE:
                return
            version, length, msg_type, seq = buf[1], buf[2], buf[3], buf[4]
            if version != PROTOCOL_VERSION or length > MAX_PAYLOAD:
                self.malformed += 1
                self.discarded_bytes += 1
                del buf[:1]
                continue
            total = OVERHEAD + length
            if len(buf) < total:
                return
            (crc,) = struct.unpack_from("<H", buf, total - 2)
            if crc != crc16_ccitt_false(bytes(buf[1 : total - 2])):
                self.crc_errors += 1
                self.discarded_bytes += 1
                del buf[:1]
                continue
            payload = bytes(buf[HEADER_SIZE : total - 2])
            del buf[:total]
            self.frames += 1
            yield RawFrame(type=msg_type, seq=seq, payload=payload)
