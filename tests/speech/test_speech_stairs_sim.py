"""Issue 8's stairway bar end to end: the CRC chain on the sim's `stairs-up` scene (the cane's ToF
camera walking towards a flight of stairs) recognises the stairway with the real `gmm-recognizer`
and its shipped model, and the real speech output names it in a real espeak-ng WAV."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from navaid.testing import run_profile
from test_speech_output import check_wav

pytestmark = [pytest.mark.slow, pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")]


def test_the_stairs_up_scene_gets_a_spoken_message_naming_the_stairway(tmp_path):
    profile = {
        "name": "stairs-speech",
        "sensor": {"plugin": "sim", "scene": "stairs-up", "mode": "tof", "camera_height": 0.8, "pitch_deg": 25, "fps": 30,
                   "min_confidence": 0.3},  # as crc.yaml's sr4000: wrapped far ranges dropped
        "scene": [{"plugin": "manhattan-floor"}, {"plugin": "free-space"}, {"plugin": "gmm-recognizer"}],
        "outputs": [{"plugin": "speech", "wav_dir": "wav"}],
        "run": {"mode": "offline"},
    }
    # on to 1.5 m from the first step, where the stairway is a safety message: the speech queue
    # runs on the wall clock, so at 3 m the stairway competes with the walk's other navigation
    # messages (a hallway, an obstacle) and is said or superseded depending on the machine's
    # speed (a CI run of 07e6af7 did not say it within the first 90 frames)
    result = run_profile(profile, out_dir=tmp_path, max_frames=150)
    assert result.exit_code == 0 and not result.report["errors"], result.report["errors"]
    assert result.report["plugins"]["gmm-recognizer"]["objects_per_class"].get("stairway", 0) > 0
    records = [json.loads(line) for line in (tmp_path / "speech.jsonl").read_text().splitlines()]
    stairway = [r for r in records if r["spoken"] and r["text"].startswith("stairway ahead")]
    assert stairway, [r["text"] for r in records]
    wav = Path(stairway[0]["wav"])
    assert wav.parent == tmp_path / "wav"
    check_wav(wav, stairway[0]["text"])
