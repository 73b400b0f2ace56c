"""Fixtures for the cane tests: the real ``navaid cane-emulator`` process on a real pty."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cane_emulator_process import EmulatorProcess  # noqa: E402


@pytest.fixture
def emulator():
    """Factory: ``emulator("--user", "follow")`` starts one; all are stopped at teardown."""
    started: list[EmulatorProcess] = []

    def start(*args: str) -> EmulatorProcess:
        emu = EmulatorProcess(*args)
        started.append(emu)
        return emu

    yield start
    for emu in started:
        if emu.proc.poll() is None:
            emu.proc.kill()
            emu.proc.wait(timeout=5)
