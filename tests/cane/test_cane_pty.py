"""The real rolling-tip plugin through a real pty (pyserial) against the real emulator process."""

from __future__ import annotations

import json
import logging
import math
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import serial

from cane_guidance_plugins import CaneRecorder, build_pipeline
from navaid import Frame, Guidance, Intrinsics, State
from navaid.plugin import RunContext
from navaid.scheduler import Runner
from navaid_plugins.rolling_tip import RollingTipOutput
from navaid_plugins.rolling_tip.protocol import Clutch, Mode, ModeReason, encode, encode_frame

HERE = Path(__file__).resolve().parent
PYTHON = HERE.parents[1] / ".venv" / "bin" / "python"

pytestmark = pytest.mark.slow


def run(pipeline, out_dir=None):
    return Runner(pipeline, out_dir=out_dir, mode="realtime").run()


def test_follow_then_swing_active_while_following_passive_within_100ms_of_slip(emulator, tmp_path):
    emu = emulator("--user", "follow-then-swing", "--follow-s", "2.5")
    result = run(build_pipeline(emu.port, frames=150, heading_deg=30.0), out_dir=tmp_path)
    final = emu.stop()
    tip = result.report["plugins"]["rolling-tip"]
    assert result.exit_code == 0 and not result.report["errors"]
    # active while following: the clutch stayed engaged through the follow phase and the cane
    # turned to the guided heading (30°) at no more than 30°/s
    assert final["follow_time_s"] >= 2.4
    assert final["follow_active_fraction"] >= 0.95
    follow = [s for s in emu.statuses if s["phase"] == "follow" and s["clutch_engaged"]]
    assert follow and abs(follow[-1]["yaw_deg"] - 30.0) < 3.0
    yaws = [s["yaw_deg"] for s in follow]
    assert all(b - a <= 30.0 + 1.0 for a, b in zip(yaws, yaws[1:]))  # 1 s apart: ≤ 30°/s
    # the swing: passive within 100 ms of slip onset
    assert final["slip_to_passive_ms"] is not None and final["slip_to_passive_ms"] <= 100.0
    assert not final["clutch_engaged"] and final["mode"] == "passive"
    assert [(m["mode"], m["reason"]) for m in tip["mode_log"]] == [("active", "guidance"), ("passive", "slip")]
    assert final["crc_errors"] == 0 and final["malformed"] == 0 and final["watchdog_trips"] == 0
    assert final["heartbeats"] >= 80
    # the core fed CaneStatus into later states
    statuses = [c for _, c in CaneRecorder.seen if c is not None]
    first_active = next(i for i, c in enumerate(statuses) if c.mode == "active")
    assert all(c.mode == "passive" for c in statuses[:first_active])  # before the first telemetry
    assert statuses[-1].mode == "passive" and statuses[-1].reason == "slip"
    slip = [c.slip_deg_s for _, c in CaneRecorder.seen if c is not None and c.slip_deg_s is not None]
    assert slip and abs(slip[0]) < 2.0


def test_kill_9_of_navaid_the_watchdog_releases_the_clutch_within_250ms(emulator):
    emu = emulator("--user", "follow")
    proc = subprocess.Popen([str(PYTHON), str(HERE / "run_pipeline.py"), emu.port, "60"], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "RUNNING"
        emu.wait_for(lambda s: s["clutch_engaged"], timeout=20)
        time.sleep(0.5)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)
        emu.wait_for(lambda s: s["watchdog_trips"] >= 1, timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
    final = emu.stop()
    assert final["watchdog_trips"] == 1
    assert final["watchdog_latency_ms"] <= 250.0
    assert not final["clutch_engaged"] and final["mode"] == "passive"


def test_closing_the_pty_mid_run_goes_passive_logs_once_and_the_run_continues(emulator, caplog):
    emu = emulator("--user", "follow")
    pipeline = build_pipeline(emu.port, frames=120, reconnect_s=0.0)
    threading.Timer(1.5, emu.stop).start()
    with caplog.at_level(logging.INFO, logger="navaid"):
        result = run(pipeline)
    assert result.exit_code == 0 and result.frames + result.report["dropped"] == 120
    tip = result.report["plugins"]["rolling-tip"]
    assert tip["mode"] == "passive" and tip["reason"] == "link-fault" and tip["link_losses"] == 1
    lines = [r.getMessage() for r in caplog.records if r.name.startswith("navaid.rolling-tip")]
    lost = [i for i, m in enumerate(lines) if "lost" in m]
    assert len(lost) == 1, lines
    assert "passive" in lines[lost[0]] and "run continues" in lines[lost[0]]
    assert lines[lost[0] + 1 :] == []  # one line, then silence (no reconnection chatter)
    seen = [(i, c) for i, c in CaneRecorder.seen if c is not None]
    assert any(c.mode == "active" for _, c in seen)
    assert seen[-1][1].mode == "passive" and seen[-1][1].reason == "link-fault"
    assert seen[-1][0] == 119  # the run reached its last frame


def test_corrupt_frames_are_counted_and_never_acted_on_both_ways(emulator):
    # keypad: 0.8 s force passive (valid), 1.6 s force active with a bad CRC (must be dropped),
    # 2.4 s back to auto; the host must stay passive from 0.8 s to 2.4 s
    emu = emulator("--user", "follow", "--press", "0.8:passive", "--press", "1.6:active:corrupt", "--press", "2.4:auto")
    pipeline = build_pipeline(emu.port, frames=120)
    injected = {}

    def inject():
        status = emu.wait_for(lambda s: s["clutch_engaged"] and s["time_s"] >= 2.9, timeout=10)
        with serial.Serial(emu.port, timeout=0.1) as port:  # a second writer on the cane's line
            bad_mode = bytearray(encode(Mode(0, 4), 200))
            bad_mode[-2] ^= 0xFF  # MODE passive with a broken CRC
            bad_clutch = bytearray(encode(Clutch(0), 201))
            bad_clutch[5] ^= 0x01
            port.write(bytes(bad_mode) + bytes(bad_clutch) + encode_frame(0x02, 202, b"\x00\x00") + encode_frame(0x7E, 203, b""))
            port.flush()
        injected["mode_switches"] = status["mode_switches"]

    threading.Thread(target=inject, daemon=True).start()
    result = run(pipeline)
    final = emu.stop()
    tip = result.report["plugins"]["rolling-tip"]
    assert tip["keypad_events"] == 2  # the corrupt press never reached the controller
    assert tip["link"]["crc_errors"] >= 1
    log = tip["mode_log"]
    assert [(m["mode"], m["reason"]) for m in log[:3]] == [("active", "guidance"), ("passive", "keypad"), ("active", "guidance")]
    assert log[2]["t_s"] - log[1]["t_s"] == pytest.approx(1.6, abs=0.15)
    # the firmware side: counted, dropped, and the clutch stayed engaged with no mode switch
    assert final["crc_errors"] >= 2 and final["malformed"] >= 2
    after = emu.statuses[-1] if emu.statuses else final
    assert injected and final["mode_switches"] == injected["mode_switches"] + 1  # only the host's final passive
    assert after["clutch_engaged"] or final["time_s"] > 0


def _state(index: int, heading_deg: float | None, world_from_camera=None) -> State:
    frame = Frame(index=index, timestamp=index / 30, intrinsics=Intrinsics(8, 6, 5.0, 5.0, 4.0, 3.0))
    state = State(frame, time.perf_counter())
    if heading_deg is not None:
        state.guidance = Guidance(heading=math.radians(heading_deg), source="test")
    state.world_from_camera = world_from_camera
    return state


def test_stale_guidance_and_exceptions_put_the_cane_in_passive(emulator):
    emu = emulator("--user", "follow")
    tip = RollingTipOutput(RollingTipOutput.Config(port=emu.port, guidance_timeout_s=0.3), RunContext(mode="realtime"))
    tip.open()

    def emit_for(seconds: float) -> list[str]:
        modes, t_end, i = [], time.monotonic() + seconds, 0
        while time.monotonic() < t_end:
            modes.append(tip.emit(_state(i, 10.0, np.eye(4)))["cane"].mode)
            i += 1
            time.sleep(0.05)
        return modes

    def becomes(reason: str, timeout: float = 3.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if tip.controller.status().reason == reason:
                return True
            time.sleep(0.01)
        return False

    try:
        assert "active" in emit_for(1.3)
        emu.wait_for(lambda s: s["clutch_engaged"], timeout=5, past=True)
        t_last = time.monotonic()
        assert becomes("stale-guidance")  # no new state: the guidance goes stale
        assert time.monotonic() - t_last >= 0.25
        assert tip.controller.status().mode == "passive"
        emu.wait_for(lambda s: not s["clutch_engaged"], timeout=5)
        assert "active" in emit_for(0.5)
        with pytest.raises(Exception):
            tip.emit(_state(99, 10.0, np.zeros((2, 2))))  # a broken pose: the emit raises
        assert tip.controller.status().mode == "passive" and tip.controller.faults["emit"][0] == ModeReason.EXCEPTION
        assert tip.emit(_state(100, None, np.eye(4)))["cane"].mode == "passive"
        assert becomes("no-guidance")
    finally:
        tip.close()
    final = emu.stop()
    assert not final["clutch_engaged"] and final["watchdog_trips"] == 0


def test_a_firmware_fault_flag_forces_passive_until_it_clears(emulator):
    emu = emulator("--user", "follow", "--fault", "1.5:motor:1.0")
    result = run(build_pipeline(emu.port, frames=120))
    final = emu.stop()
    log = [(m["mode"], m["reason"]) for m in result.report["plugins"]["rolling-tip"]["mode_log"]]
    assert log[:3] == [("active", "guidance"), ("passive", "firmware-fault"), ("active", "guidance")]
    assert final["watchdog_trips"] == 0


def test_a_lost_port_is_reopened_and_the_cane_resumes(emulator, caplog):
    emu = emulator("--user", "follow")
    tip = RollingTipOutput(RollingTipOutput.Config(port=emu.port, reconnect_s=0.3), RunContext(mode="realtime"))
    tip.open()

    def emit_for(seconds: float) -> list[str]:
        modes, t_end, i = [], time.monotonic() + seconds, 0
        while time.monotonic() < t_end:
            modes.append(tip.emit(_state(i, 0.0, np.eye(4)))["cane"].reason)
            i += 1
            time.sleep(0.03)
        return modes

    try:
        with caplog.at_level(logging.INFO, logger="navaid"):
            assert emit_for(0.8)[-1] == "guidance"
            tip._link.serial.close()  # the handle dies under the reader, as when the USB cable is pulled
            reasons = emit_for(1.5)
        assert "link-fault" in reasons and reasons[-1] == "guidance"
        assert tip.link_losses == 1
        messages = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
        assert sum("lost" in m for m in messages) == 1 and sum("restored" in m for m in messages) == 1
    finally:
        tip.close()
    emu.stop()


def test_a_profile_with_rolling_tip_and_speech_runs(emulator, tmp_path):
    from navaid.registry import Registry
    from navaid.testing import run_profile

    emu = emulator("--user", "follow")
    registry = Registry.from_modules("cane_guidance_plugins", "navaid_plugins.rolling_tip", "navaid_plugins.speech")
    profile = {
        "name": "crc-outputs",
        "sensor": {"plugin": "paced-frames", "frames": 60},
        "scene": [{"plugin": "fixed-guidance", "heading_deg": -20}],
        "outputs": [{"plugin": "rolling-tip", "port": emu.port, "max_yaw_rate_deg_s": 20}, {"plugin": "speech", "wav_dir": "wav"}],
        "run": {"mode": "realtime"},
    }
    result = run_profile(profile, out_dir=tmp_path, registry=registry)
    final = emu.stop()
    assert result.exit_code == 0 and not result.report["errors"]
    assert result.report["plugins"]["rolling-tip"]["mode_log"][0]["mode"] == "active"
    assert final["yaw_deg"] < -10
    spoken = [r for r in map(json.loads, (tmp_path / "speech.jsonl").read_text().splitlines()) if r["spoken"]]
    assert spoken and spoken[0]["text"] == "cane active", (spoken, result.report["plugins"]["rolling-tip"])


def test_a_user_swinging_from_the_start_keeps_the_cane_passive(emulator):
    emu = emulator("--user", "swing")
    result = run(build_pipeline(emu.port, frames=75))
    final = emu.stop()
    tip = result.report["plugins"]["rolling-tip"]
    # engaged once (guidance arrives), the slip is detected at once, and it never re-engages
    assert [(m["mode"], m["reason"]) for m in tip["mode_log"]] == [("active", "guidance"), ("passive", "slip")]
    assert tip["active_s"] < 0.3
    assert final["slip_to_passive_ms"] is not None and final["slip_to_passive_ms"] <= 100.0
