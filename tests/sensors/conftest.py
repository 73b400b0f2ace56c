"""Fixtures of the device-sensor tests: the shared SR4000 data and the libMesaSR stand-in."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
SR4000_SAMPLES = SHARED_DATA / "sr4000_vcu_samples"
STANDIN_SOURCE = Path(__file__).with_name("mesasr_standin.c")


@pytest.fixture(scope="session")
def sr4000_samples() -> Path:
    """../shared/data/sr4000_vcu_samples (internal testing only: read in place, never copied)."""
    if not SR4000_SAMPLES.is_dir():
        pytest.skip(f"SR4000 samples not found at {SR4000_SAMPLES} (../shared/data beside the checkout)")
    return SR4000_SAMPLES


@pytest.fixture(scope="session")
def mesasr_standin(tmp_path_factory) -> Path:
    """The libMesaSR stand-in (tests/sensors/mesasr_standin.c) built with gcc as a shared library."""
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc is not installed: cannot build the libMesaSR stand-in")
    out = tmp_path_factory.mktemp("mesasr") / "libmesasr_standin.so"
    subprocess.run(
        [gcc, "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-o", str(out), str(STANDIN_SOURCE), "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    return out
