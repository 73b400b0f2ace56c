"""pytest plugin for plugin authors (entry point ``pytest11``: loaded automatically).

Fixtures:

* ``navaid_registry``: the registry of installed plugins (entry points).
* ``navaid_run``: ``navaid_run(profile_path_or_dict, out_dir=None, overrides=(), recording=None,
  mode=None, max_frames=None, extra_modules=())`` runs a profile offline and returns the
  :class:`~navaid.scheduler.RunResult`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from .pipeline import Pipeline
from .profile import load_profile, profile_from_dict
from .registry import Registry, get_registry
from .scheduler import Runner, RunResult

__all__ = ["run_profile"]


def run_profile(
    profile: str | Path | dict[str, Any],
    out_dir: Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    recording: str | Path | None = None,
    mode: str | None = None,
    max_frames: int | None = None,
    registry: Registry | None = None,
) -> RunResult:
    """Load, build and run a profile (a file or a dict); ``recording`` replaces its sensor."""
    registry = registry or get_registry()
    sets = list(overrides)
    if recording is not None:
        sets.insert(0, "sensor=" + json.dumps({"plugin": "recording", "path": str(recording)}))
    if isinstance(profile, dict):
        prof = profile_from_dict(profile, registry, overrides=sets)
    else:
        prof = load_profile(profile, registry, overrides=sets)
    mode = mode or prof.run.mode
    pipeline = Pipeline.build(prof, registry, out_dir=out_dir, mode=mode)
    runner = Runner(
        pipeline,
        out_dir=out_dir,
        mode=mode,
        max_frames=max_frames or prof.run.max_frames,
        rate=prof.run.rate,
        write_state=prof.run.write_state,
    )
    return runner.run()


@pytest.fixture
def navaid_registry() -> Registry:
    """The registry of installed navaid plugins."""
    return get_registry()


@pytest.fixture
def navaid_run(tmp_path: Path):
    """Run a profile offline into a temporary folder; see :func:`run_profile`."""

    def _run(profile, out_dir: Path | None = None, **kwargs) -> RunResult:
        return run_profile(profile, out_dir=out_dir or tmp_path / "run", **kwargs)

    return _run
