"""The conformance suite of navaid.testing, on a conforming and on a broken plugin."""

from __future__ import annotations

from navaid.testing import check_conformance


def test_conforming_plugin_passes(tmp_path, memory_registry, navaid_conformance):
    profile = {"name": "c", "sensor": {"plugin": "memory", "frames": 6}, "estimators": [{"plugin": "null-estimator"}]}
    navaid_conformance("null-estimator", profile, registry=memory_registry)


def test_violations_are_reported(tmp_path, memory_registry):
    profile = {"name": "c", "sensor": {"plugin": "memory", "frames": 4}, "scene": [{"plugin": "undeclared-scene"}]}
    problems = check_conformance("undeclared-scene", profile, tmp_path, registry=memory_registry)
    assert any("raised during run a" in p and "does not declare" in p for p in problems)
