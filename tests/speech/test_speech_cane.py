"""Speech announces the cane's mode changes reported by the real rolling-tip output (real pty,
real emulator process)."""

from __future__ import annotations

import json
import shutil

import pytest

from cane_emulator_process import EmulatorProcess
from cane_guidance_plugins import build_pipeline
from navaid.scheduler import Runner
from navaid_plugins.speech import SpeechOutput

pytestmark = [pytest.mark.slow, pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")]


def test_cane_mode_changes_are_spoken(tmp_path):
    emu = EmulatorProcess("--user", "follow-then-swing", "--follow-s", "2.0")
    try:
        speech = (SpeechOutput, SpeechOutput.Config(wav_dir="wav"))
        pipeline = build_pipeline(emu.port, frames=120, out_dir=tmp_path, extra_outputs=[speech])
        result = Runner(pipeline, out_dir=tmp_path, mode="realtime").run()
    finally:
        final = emu.stop()
    assert result.exit_code == 0 and not result.report["errors"]
    assert final["slip_to_passive_ms"] is not None
    recs = [json.loads(line) for line in (tmp_path / "speech.jsonl").read_text().splitlines()]
    spoken = [r["text"] for r in recs if r["spoken"]]
    assert spoken[:2] == ["cane active", "cane passive"], (recs, result.report["plugins"]["rolling-tip"])
    assert all(r["latency_ms"] <= 300.0 for r in recs if r["spoken"])
