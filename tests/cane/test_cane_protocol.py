"""Framing, CRC-16/CCITT-FALSE, messages and the resynchronising stream decoder."""

from __future__ import annotations

import binascii
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navaid_plugins.rolling_tip.protocol import (
    START,
    Clutch,
    Heartbeat,
    KeypadEvent,
    MalformedMessage,
    Mode,
    MotorTarget,
    RawFrame,
    SequenceCounter,
    StreamDecoder,
    Telemetry,
    crc16_ccitt_false,
    encode,
    parse_message,
)

MESSAGES = [
    Heartbeat(host_time_ms=123456),
    Clutch(engage=1),
    MotorTarget(kind=1, value=-250000),
    Mode(mode=0, reason=4),
    Telemetry(1_000_000, -12345, 10, -20, 30, -6000, 12, 7500, 1, 1, 0x10, 200),
    KeypadEvent(key=2, pressed=1),
]


@pytest.mark.parametrize(
    "data, crc",
    [(b"123456789", 0x29B1), (b"", 0xFFFF), (b"A", 0xB915), (bytes(range(256)), binascii.crc_hqx(bytes(range(256)), 0xFFFF))],
)
def test_crc16_ccitt_false_vectors(data, crc):
    assert crc16_ccitt_false(data) == crc


@given(st.binary(max_size=200))
def test_crc_matches_the_standard_library(data):
    assert crc16_ccitt_false(data) == binascii.crc_hqx(data, 0xFFFF)


def test_heartbeat_frame_bytes():
    frame = encode(Heartbeat(host_time_ms=0x04030201), seq=7)
    body = bytes([1, 4, 0x01, 7, 1, 2, 3, 4])
    assert frame == bytes([START]) + body + struct.pack("<H", crc16_ccitt_false(body))
    assert len(encode(MESSAGES[4], 0)) == 7 + 24


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_round_trip(message):
    decoder = StreamDecoder()
    (frame,) = list(decoder.feed(encode(message, seq=42)))
    assert frame.seq == 42
    assert parse_message(frame) == message


def test_unknown_type_and_wrong_size_are_malformed():
    with pytest.raises(MalformedMessage):
        parse_message(RawFrame(type=0x7E, seq=0, payload=b""))
    with pytest.raises(MalformedMessage):
        parse_message(RawFrame(type=0x02, seq=0, payload=b"\x01\x02"))


def test_bad_crc_counted_and_next_frame_recovered():
    good = encode(Clutch(engage=1), 1)
    bad = bytearray(encode(Clutch(engage=0), 2))
    bad[5] ^= 0x01  # flip the payload bit: clutch 0 → 1 would be acted on if not caught
    decoder = StreamDecoder()
    frames = list(decoder.feed(bytes(bad) + good))
    assert decoder.crc_errors == 1
    assert [parse_message(f) for f in frames] == [Clutch(engage=1)]


def test_false_start_with_long_length_does_not_swallow_a_frame():
    decoder = StreamDecoder()
    junk = bytes([START, 1, 60, 0x01, 0])  # a plausible header promising 60 bytes
    good = encode(Heartbeat(host_time_ms=5), 9)
    frames = list(decoder.feed(junk + good + encode(Heartbeat(host_time_ms=6), 10) * 6))
    assert [parse_message(f).host_time_ms for f in frames][:2] == [5, 6]
    assert decoder.crc_errors == 1


def test_bad_version_and_oversize_length_are_malformed():
    decoder = StreamDecoder()
    data = bytes([START, 2, 1, 1, 0, 0, 0, 0]) + bytes([START, 1, 200, 1, 0])
    assert list(decoder.feed(data)) == []
    assert decoder.malformed == 2


def test_sequence_gaps_are_counted():
    counter = SequenceCounter()
    for seq in (250, 251, 253, 0, 1):
        counter.received(seq)
    assert counter.lost == 1 + 2


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(range(len(MESSAGES))), st.binary(max_size=12), st.integers(1, 7)),
        min_size=1,
        max_size=20,
    )
)
def test_decoder_resyncs_through_garbage_in_any_chunking(items):
    """Valid frames separated by garbage without start bytes are all recovered, however the
    stream is cut into reads; nothing invalid is ever returned."""
    stream = bytearray()
    expected = []
    for i, (index, garbage, _) in enumerate(items):
        stream += garbage.replace(bytes([START]), b"\x00")
        stream += encode(MESSAGES[index], i)
        expected.append(MESSAGES[index])
    decoder = StreamDecoder()
    got = []
    pos = 0
    chunks = [c for _, _, c in items]
    k = 0
    while pos < len(stream):
        step = chunks[k % len(chunks)]
        got += [parse_message(f) for f in decoder.feed(bytes(stream[pos : pos + step]))]
        pos += step
        k += 1
    assert got == expected
    assert decoder.crc_errors == 0


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(range(len(MESSAGES))), min_size=3, max_size=8), st.data())
def test_a_flipped_bit_is_never_acted_on(indices, data):
    """Flip one bit anywhere in a stream of frames: the damaged frame is dropped (counted), the
    others after it are still decoded, and nothing that was not sent comes out."""
    frames = [encode(MESSAGES[i], n) for n, i in enumerate(indices)]
    victim = data.draw(st.integers(0, len(frames) - 1))
    bit = data.draw(st.integers(0, len(frames[victim]) * 8 - 1))
    damaged = bytearray(frames[victim])
    damaged[bit // 8] ^= 1 << (bit % 8)
    stream = b"".join(frames[:victim]) + bytes(damaged) + b"".join(frames[victim + 1 :])
    decoder = StreamDecoder()
    got = [(f.seq, parse_message(f)) for f in decoder.feed(stream + encode(Heartbeat(0), 99) * 4)]
    sent = [(n, MESSAGES[i]) for n, i in enumerate(indices)]
    expected = [m for m in sent if m[0] != victim]
    assert [g for g in got if g[0] != 99] == expected
    assert decoder.crc_errors + decoder.malformed >= 1 or decoder.discarded_bytes > 0  # damaged start byte: skipped as garbage


def test_the_protocol_document_examples_are_what_the_code_sends():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "cane-protocol.md").read_text()
    examples = [
        (Heartbeat(1000), 0),
        (Clutch(1), 1),
        (MotorTarget(1, 366000), 2),
        (Mode(0, 4), 3),
        (KeypadEvent(2, 1), 7),
        (Telemetry(10000, 2048, -5, 0, 8, -6304, 0, 7513, 1, 1, 0, 3), 5),
    ]
    for message, seq in examples:
        assert encode(message, seq).hex(" ").upper() in doc, message
    assert "0x29B1" in doc and "CRC-16/CCITT-FALSE" in doc
