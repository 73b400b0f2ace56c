"""pytest plugin for plugin authors (entry point ``pytest11``: loaded automatically).

Fixtures:

* ``navaid_registry``: the registry of installed plugins (entry points).
* ``navaid_run``: ``navaid_run(profile_path_or_dict, out_dir=None, overrides=(), recording=None,
  mode=None, max_frames=None, registry=None)`` runs a profile and returns the
  :class:`~navaid.scheduler.RunResult` (files in a temporary folder unless ``out_dir`` is given).
* ``navaid_conformance``: ``navaid_conformance(plugin_name, profile_dict)`` asserts that a plugin
  honours the contract (documented config, known fields, declared outputs only, idempotent close,
  the same output offline twice).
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

__all__ = ["run_profile", "check_conformance"]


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


# -- conformance suite ------------------------------------------------------------------------


def _comparable(out_dir: Path) -> list[dict[str, Any]]:
    """state.jsonl without timings (which differ run to run)."""
    rows = []
    path = out_dir / "state.jsonl"
    for line in path.read_text().splitlines() if path.exists() else []:
        row = json.loads(line)
        row.pop("timings_ms", None)
        rows.append(row)
    return rows


def check_conformance(
    plugin_name: str,
    profile: dict[str, Any],
    tmp_dir: Path,
    registry: Registry | None = None,
    max_frames: int | None = 10,
) -> list[str]:
    """Check a plugin against the navaid contract; returns the list of violations (empty = ok).

    ``profile`` is a profile dict that uses the plugin (with a sensor that needs no hardware, e.g.
    ``recording`` or ``sim``). Checked: the class documents itself and every config field (unit and
    bounds in a description) and forbids unknown keys; its ``needs``/``uses``/``provides`` name known
    state fields (custom ones contain a dot); a run returns only declared fields (no plugin errors);
    ``close()`` is idempotent; two offline runs in one process give the same state.jsonl (no state
    kept between runs, deterministic offline).
    """
    from .plugin import PluginConfig
    from .state import ALL_FIELDS

    registry = registry or get_registry()
    problems: list[str] = []
    cls = registry.get(plugin_name)
    if not (cls.__doc__ or "").strip():
        problems.append(f"{plugin_name}: the class has no docstring")
    if cls.Config.model_config.get("extra") != "forbid":
        problems.append(f"{plugin_name}: Config must forbid unknown keys (subclass navaid.PluginConfig)")
    for field_name, field in cls.Config.model_fields.items():
        if not field.description:
            problems.append(f"{plugin_name}: config field {field_name!r} has no description")
    for attr in ("needs", "uses", "provides"):
        for name in getattr(cls, attr):
            if name not in ALL_FIELDS and "." not in name:
                problems.append(f"{plugin_name}: `{attr}` names unknown state field {name!r}")
    if not issubclass(cls.Config, PluginConfig):
        problems.append(f"{plugin_name}: Config must subclass navaid.PluginConfig")

    results = []
    for run in ("a", "b"):
        out = tmp_dir / f"conformance-{run}"
        result = run_profile(profile, out_dir=out, registry=registry, max_frames=max_frames, mode="offline")
        results.append(result)
        mine = {k: v for k, v in result.report["error_counts"].items() if k.split("#")[0] == plugin_name}
        if mine:
            errors = [e["error"] for e in result.report["errors"] if e["plugin"].split("#")[0] == plugin_name]
            problems.append(f"{plugin_name}: raised during run {run}: {errors[:3]}")
    if _comparable(tmp_dir / "conformance-a") != _comparable(tmp_dir / "conformance-b"):
        problems.append(f"{plugin_name}: two offline runs of the same profile gave different state.jsonl")

    prof = profile_from_dict(profile, registry)
    pipeline = Pipeline.build(prof, registry, out_dir=None)
    instance = next(p for p in pipeline.plugins() if p.name == plugin_name)
    try:
        instance.open()
        instance.close()
        instance.close()
    except Exception as exc:  # noqa: BLE001 - reported as a violation
        problems.append(f"{plugin_name}: open/close twice raised {type(exc).__name__}: {exc}")
    return problems


@pytest.fixture
def navaid_conformance(tmp_path: Path):
    """``navaid_conformance(plugin_name, profile_dict)`` asserts the plugin honours the contract
    (see :func:`check_conformance`)."""

    def _check(plugin_name: str, profile: dict[str, Any], **kwargs) -> None:
        problems = check_conformance(plugin_name, profile, tmp_path, **kwargs)
        assert not problems, "\n".join(problems)

    return _check
