"""Shared helpers of the gmm-recognizer tests: rendered recogniser scenes (cached per session)
and the real SR4000 frames of ../shared/data (skipped when absent; never copied here)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
SR4000_Y1 = "sr4000_vcu_samples/slam_matlab_VRO_Translation/Y1"


def data_path(name: str) -> Path:
    """A data set of ../shared/data, or a skip when it is absent."""
    path = DATA / name
    if not path.exists():
        pytest.skip(f"{path} is absent (real frames are read from ../shared/data beside the checkout)")
    return path


@lru_cache(maxsize=64)
def labelled(cls: str, index: int, kind: str = "type2", seed: int = 7, mode: str = "tof"):
    """Scene ``index`` of class ``cls`` rendered with its labels (see ``scenes.py``)."""
    from navaid_plugins.gmm_recognizer.scenes import draw_specs, render_spec

    return render_spec(draw_specs(cls, index + 1, seed=seed, kind=kind, mode=mode)[index])


def sr4000_frames(name: str = SR4000_Y1) -> list:
    """The frames of an SR4000 ASCII-export folder, read by the SR4000 reader of the recording plugin."""
    from navaid_plugins.recording.sr4000 import open_source

    class _Config:
        intrinsics = None

    return list(open_source(data_path(name), _Config()))
