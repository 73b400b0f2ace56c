"""The real speech plugin with real espeak-ng synthesis into WAV files."""

from __future__ import annotations

import json
import math
import shutil
import time
import wave
from pathlib import Path

import numpy as np
import pytest

from navaid import Frame, Intrinsics, Obstacle, State
from navaid.pipeline import Pipeline
from navaid.plugin import RunContext
from navaid.scheduler import Runner
from navaid_plugins.speech import Message, Priority, SpeechOutput
from navaid_plugins.speech.messages import place_phrase

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
INTR = Intrinsics(8, 6, 5.0, 5.0, 4.0, 3.0)


def make(tmp_path: Path, **config) -> SpeechOutput:
    out = SpeechOutput(SpeechOutput.Config(wav_dir="wav", **config), RunContext(out_dir=tmp_path))
    out.open()
    return out


def records(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "speech.jsonl").read_text().splitlines()]


def check_wav(path: Path, text: str, rate_wpm: int = 175) -> float:
    """A real utterance: 16-bit mono, not silent, and as long as its words take to say."""
    with wave.open(str(path), "rb") as w:
        assert w.getsampwidth() == 2 and w.getnchannels() == 1
        rate = w.getframerate()
        samples = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
    duration = samples.size / rate
    words = len(text.replace(".", " ").split())
    expected = words * 60.0 / rate_wpm
    assert 0.5 * expected <= duration <= 3.0 * expected + 0.6, (duration, expected, text)
    rms = math.sqrt(float(np.mean(samples**2)))
    assert rms > 300, f"{path} is (nearly) silent: RMS {rms:.0f}"
    window = int(0.02 * rate)
    voiced = np.sqrt(np.mean(samples[: samples.size // window * window].reshape(-1, window) ** 2, axis=1)) > 200
    assert voiced.mean() > 0.3, f"{path}: only {voiced.mean():.0%} of 20 ms windows carry sound"
    return duration


def obstacle_state(index: int, distance: float, bearing_deg: float) -> State:
    state = State(Frame(index=index, timestamp=index / 30, intrinsics=INTR), t_received=time.perf_counter())
    state.obstacles = [Obstacle(np.zeros(3), np.zeros((4, 2)), 0.8, distance, math.radians(bearing_deg))]
    return state


def test_state_change_starts_synthesis_within_300ms_and_writes_a_real_wav(tmp_path):
    out = make(tmp_path)
    try:
        out.emit(obstacle_state(0, 1.0, 30))
        extra = out.finish()
    finally:
        out.close()
    (rec,) = records(tmp_path)
    assert rec["text"] == "obstacle ahead, one metre, left" and rec["priority"] == "safety" and rec["spoken"]
    assert rec["latency_ms"] <= 300.0 and rec["end_to_end_ms"] <= 300.0
    assert rec["time"] == pytest.approx(time.time(), abs=30)
    duration = check_wav(Path(rec["wav"]), rec["text"])
    assert rec["duration_s"] == pytest.approx(duration, abs=1e-3)
    assert rec["played_s"] >= duration  # wav_realtime: the speaker was busy while it "played"
    assert extra["utterances"] == 1 and extra["latency_ms_max"] <= 300.0


def test_burst_of_100_messages_in_1s_yields_at_most_3_utterances_with_the_last_safety_one(tmp_path):
    out = make(tmp_path)
    last_safety = None
    try:
        t0 = time.perf_counter()
        for i in range(100):
            kind = i % 4
            if kind == 0:  # an obstacle drawing nearer: safety within 1.5 m
                distance = 3.0 - 2.5 * i / 99
                text = place_phrase("obstacle", distance, math.radians(-30 if i % 8 else 30))
                prio = Priority.SAFETY if distance <= 1.5 else Priority.NAVIGATION
                key = "obstacle"
            elif kind == 1:
                text, prio, key = place_phrase("doorway", 5.0 - i / 25, 0.0), Priority.NAVIGATION, "object:doorway"
            elif kind == 2:
                text, prio, key = f"turn {'left' if i % 3 else 'right'} in {i} metres", Priority.NAVIGATION, "guidance"
            else:
                text, prio, key = place_phrase("chair", 2.0 + i / 50, math.radians(70)), Priority.INFO, "object:chair"
            now = time.perf_counter()
            out.submit(Message(text=text, priority=prio, key=key, t_state=now, t_queued=now))
            if prio == Priority.SAFETY:
                last_safety = text
            time.sleep(max(0.0, t0 + (i + 1) * 0.01 - time.perf_counter()))
        assert time.perf_counter() - t0 < 1.2
        extra = out.finish()
    finally:
        out.close()
    recs = records(tmp_path)
    assert len(recs) == 100  # every message logged, spoken or dropped
    utterances = {r["utterance"] for r in recs if r["spoken"]}
    assert 1 <= len(utterances) <= 3 and extra["utterances"] == len(utterances)
    assert any(r["text"] == last_safety and r["spoken"] for r in recs)
    assert {r["reason"] for r in recs if not r["spoken"]} <= {"superseded", "stale", "duplicate"}
    wavs = sorted((tmp_path / "wav").glob("*.wav"))
    assert len(wavs) == len(utterances)
    texts = {r["utterance"]: r["text"] for r in recs if r["spoken"]}
    for wav in wavs:
        number = int(wav.stem.split("-")[1])
        spoken = ". ".join(r["text"] for r in recs if r.get("utterance") == number)
        check_wav(wav, spoken)
        assert texts[number] in spoken


def test_a_new_safety_message_interrupts_a_less_important_utterance(tmp_path):
    out = make(tmp_path)
    long_instruction = "continue straight along the corridor for twenty metres, then turn left at the second door"
    try:
        now = time.perf_counter()
        out.submit(Message(long_instruction, Priority.NAVIGATION, "guidance", now, now))
        deadline = time.perf_counter() + 5
        while not out.speaking and time.perf_counter() < deadline:
            time.sleep(0.01)
        time.sleep(0.6)
        now = time.perf_counter()
        out.submit(Message("obstacle ahead, half a metre", Priority.SAFETY, "obstacle", now, now))
        out.finish()
    finally:
        out.close()
    first, second = records(tmp_path)
    assert first["text"] == long_instruction and first["interrupted"]
    assert first["played_s"] < first["duration_s"] - 1.0
    assert second["text"] == "obstacle ahead, half a metre" and second["spoken"] and not second["interrupted"]
    assert second["latency_ms"] <= 300.0
    check_wav(Path(second["wav"]), second["text"])


def test_a_run_speaks_the_stairway_and_the_obstacle(tmp_path):
    from cane_guidance_plugins import PacedFrames
    from speech_scene_plugins import ApproachScene

    ctx = lambda: RunContext(out_dir=tmp_path, mode="realtime")  # noqa: E731
    pipeline = Pipeline(
        sensor=PacedFrames(PacedFrames.Config(frames=75), ctx()),
        scene=[ApproachScene(ApproachScene.Config(), ctx())],
        outputs=[SpeechOutput(SpeechOutput.Config(wav_dir="wav"), ctx())],
    )
    result = Runner(pipeline, out_dir=tmp_path, mode="realtime").run()
    assert result.exit_code == 0 and not result.report["errors"]
    recs = records(tmp_path)
    spoken = [r for r in recs if r["spoken"]]
    assert spoken[0]["text"] == "stairway ahead, five metres"
    assert spoken[0]["latency_ms"] <= 300.0 and spoken[0]["end_to_end_ms"] <= 300.0
    assert any(r["text"] == "obstacle ahead, one metre, left" and r["priority"] == "safety" for r in spoken)
    report = result.report["plugins"]["speech"]
    assert report["utterances"] == len({r["utterance"] for r in spoken})
    for r in spoken:
        assert Path(r["wav"]).exists()


@pytest.mark.skipif(Path("/dev/snd").exists(), reason="this machine has a sound card: the device path would work")
def test_without_an_audio_device_messages_are_logged_as_errors_and_the_output_carries_on(tmp_path, caplog):
    out = SpeechOutput(SpeechOutput.Config(), RunContext(out_dir=tmp_path))
    out.open()
    try:
        out.emit(obstacle_state(0, 1.0, 30))
        out.emit(obstacle_state(1, 0.5, -30))
        extra = out.finish()
    finally:
        out.close()
    recs = records(tmp_path)
    assert recs and all(not r["spoken"] and r["reason"] == "error" and "espeak-ng failed" in r["error"] for r in recs)
    assert extra["errors"] == len({r["utterance"] for r in recs})
    assert any("speech synthesis failed" in r.getMessage() for r in caplog.records)


def test_a_missing_espeak_is_a_clear_error(tmp_path):
    from navaid import PluginError

    out = SpeechOutput(SpeechOutput.Config(executable="no-such-espeak-ng"), RunContext(out_dir=tmp_path))
    with pytest.raises(PluginError, match="espeak-ng not found"):
        out.open()
    out.close()
