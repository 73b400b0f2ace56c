"""Every shipped profile goes through the regression harness: `navaid regress --all` passes on the
shipped goldens, every profile is validated, and every profile is in the manifest."""

from __future__ import annotations

import pytest

from navaid.regress import Manifest, format_table, plan_replays, run_regress
from navaid.registry import get_registry
from navaid.profile import load_profile
from tests.conftest import ROOT

MANIFEST = Manifest.load(ROOT / "profiles" / "regress" / "manifest.yaml")
PROFILES = sorted((ROOT / "profiles").glob("*.yaml"))


@pytest.mark.parametrize("path", PROFILES, ids=lambda p: p.stem)
def test_profile_validates(path):
    profile = load_profile(path, get_registry())
    assert profile.name


def test_every_profile_is_in_the_manifest():
    listed = {(ROOT / c.profile).resolve() for c in MANIFEST.cases}
    assert {p.resolve() for p in PROFILES} <= listed


@pytest.mark.slow
def test_regress_all_passes_on_the_shipped_goldens(monkeypatch):
    monkeypatch.chdir(ROOT)
    replays = plan_replays(MANIFEST.cases)
    outcome = run_regress(replays, ROOT / MANIFEST.golden, jobs=2)
    assert outcome.ok, format_table(outcome)
