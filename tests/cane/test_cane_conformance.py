"""The rolling-tip and speech plugins honour the navaid plugin contract (navaid.testing)."""

from __future__ import annotations

import shutil

import pytest

from navaid.registry import Registry

MODULES = ("cane_guidance_plugins", "navaid_plugins.rolling_tip", "navaid_plugins.speech")


def test_rolling_tip_conforms_without_a_cane(navaid_conformance):
    """No cane on the port (/dev/null is no serial port): passive, one warning, no plugin errors."""
    profile = {
        "name": "tip",
        "sensor": {"plugin": "paced-frames", "frames": 10},
        "scene": [{"plugin": "fixed-guidance"}],
        "outputs": [{"plugin": "rolling-tip", "port": "/dev/null", "reconnect_s": 0}],
    }
    navaid_conformance("rolling-tip", profile, registry=Registry.from_modules(*MODULES))


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_speech_conforms(navaid_conformance):
    profile = {
        "name": "speech",
        "sensor": {"plugin": "paced-frames", "frames": 10},
        "scene": [{"plugin": "fixed-guidance"}],
        "outputs": [{"plugin": "speech", "wav_dir": "wav", "wav_realtime": False}],
    }
    navaid_conformance("speech", profile, registry=Registry.from_modules(*MODULES))
