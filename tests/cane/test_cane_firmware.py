"""The reference firmware's rules, driven with bytes on a simulated clock (no pty)."""

from __future__ import annotations

import math

import pytest

from navaid_plugins.rolling_tip.cane_model import CaneModel, UserModel
from navaid_plugins.rolling_tip.emulator import DEFAULT_GEOMETRY
from navaid_plugins.rolling_tip.firmware import Firmware
from navaid_plugins.rolling_tip.protocol import (
    Clutch,
    Fault,
    Heartbeat,
    Mode,
    MotorKind,
    MotorTarget,
    StreamDecoder,
    Telemetry,
    encode,
    encode_frame,
    parse_message,
)


def make(user: str = "follow") -> Firmware:
    return Firmware(model=CaneModel(geometry=DEFAULT_GEOMETRY, user=UserModel(behaviour=user)))


def engage(fw: Firmware, t: float) -> None:
    fw.receive(encode(Heartbeat(0), 0) + encode(Mode(1, 1), 1) + encode(Clutch(1), 2), t)


def run(fw: Firmware, t0: float, t1: float, heartbeat_every: float | None = 0.05) -> tuple[float, list]:
    decoder = StreamDecoder()
    telemetry = []
    t, next_beat = t0, t0
    while t < t1:
        if heartbeat_every is not None and t >= next_beat:
            fw.receive(encode(Heartbeat(int(t * 1e3)), 3), t)
            next_beat += heartbeat_every
        telemetry += [parse_message(f) for f in decoder.feed(fw.step(t))]
        t = round(t + 0.001, 6)
    return t, telemetry


def test_watchdog_releases_the_clutch_200_ms_after_the_last_heartbeat():
    fw = make()
    engage(fw, 0.0)
    t, _ = run(fw, 0.0, 1.0)
    assert fw.clutch
    last_beat = fw.last_heartbeat
    t_end, tel = run(fw, t, t + 0.5, heartbeat_every=None)
    assert not fw.clutch and fw.mode == 0
    assert fw.counters["watchdog_trips"] == 1
    assert 200.0 <= fw.counters["watchdog_latency_ms"] <= 201.5
    assert tel[-1].faults & Fault.WATCHDOG and tel[-1].clutch == 0
    # telemetry during the silence: engaged until 200 ms after the last heartbeat, then free
    engaged_until = max(x.time_us for x in tel if x.clutch) * 1e-6
    assert 0.19 <= engaged_until - last_beat <= 0.201


def test_clutch_engage_needs_active_mode_and_a_fresh_heartbeat():
    fw = make()
    fw.receive(encode(Clutch(1), 0), 0.0)  # no heartbeat, passive
    assert not fw.clutch
    fw.receive(encode(Heartbeat(0), 1) + encode(Clutch(1), 2), 0.01)  # still passive
    assert not fw.clutch
    fw.receive(encode(Mode(1, 1), 3) + encode(Clutch(1), 4), 0.02)
    assert fw.clutch
    assert fw.counters["rejected_commands"] == 2


def test_corrupt_and_malformed_frames_are_counted_and_never_acted_on():
    fw = make()
    engage(fw, 0.0)
    bad = bytearray(encode(Mode(0, 4), 5))
    bad[5] ^= 0x01  # mode byte flipped 0 → 1 ... and the CRC no longer matches
    bad2 = bytearray(encode(Clutch(0), 6))
    bad2[-1] ^= 0xFF
    wrong_size = encode_frame(0x02, 8, b"\x00\x00")  # CLUTCH with 2 bytes: valid CRC, malformed
    wrong_type = encode_frame(0x7E, 9, b"")  # unknown type: valid CRC, malformed
    host_telemetry = encode(Telemetry(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), 10)
    fw.receive(bytes(bad) + bytes(bad2) + wrong_size + wrong_type + host_telemetry + b"\x00\xa5\xff", 0.01)
    fw.receive(b"", 0.02)
    assert fw.clutch and fw.mode == 1
    assert fw.counters["crc_errors"] >= 2
    assert fw.counters["malformed"] >= 3
    assert fw.counters["mode_switches"] == 1


def test_angle_mode_drives_the_encoder_to_the_target():
    fw = make()
    engage(fw, 0.0)
    fw.receive(encode(MotorTarget(int(MotorKind.ANGLE), 5000), 4), 0.0)
    run(fw, 0.0, 1.0)
    assert abs(fw.model.encoder - 5000) <= 2
    assert math.degrees(fw.model.yaw) > 0


def test_swing_while_engaged_is_slip_and_passive_command_timing_is_recorded():
    fw = Firmware(model=CaneModel(geometry=DEFAULT_GEOMETRY, user=UserModel("follow-then-swing", follow_s=0.5)))
    engage(fw, 0.0)
    t, _ = run(fw, 0.0, 0.5)
    assert fw.model.phase == "follow" and fw._slip_onset is None
    t, _ = run(fw, t, 0.56)
    assert fw.model.phase == "swing" and fw._slip_onset is not None
    onset = fw._slip_onset
    fw.receive(encode(Mode(0, 4), 11), onset + 0.04)
    assert fw.counters["slip_to_passive_ms"] == pytest.approx(40.0, abs=0.01)
    assert not fw.clutch
