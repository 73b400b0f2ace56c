"""navaid regress: goldens written and passed, a change fails with a readable diff, JUnit XML,
process-pool and Dask sweeps give the same metrics as a sequential run."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
import yaml

from navaid.regress import Manifest, ManifestCase, format_table, plan_replays, run_regress, write_junit
from tests.conftest import ROOT, run_navaid

RECORDING = ROOT / "recordings" / "tum_fr1_rpy.mcap"


@pytest.fixture
def setup(tmp_path):
    profile = tmp_path / "odo.yaml"
    profile.write_text(
        f"name: odo\nsensor: {{plugin: recording, path: {RECORDING}}}\n"
        "estimators: [{plugin: dense-odometry}]\n"
    )
    golden = tmp_path / "golden"
    golden.mkdir()
    (golden / "tolerances.yaml").write_text(
        yaml.safe_dump({"frames": {"abs": 0}, "trajectory.*": {"abs": 1e-6}, "plugin_errors": {"abs": 0}})
    )
    manifest = tmp_path / "regress.yaml"
    manifest.write_text(yaml.safe_dump({"golden": str(golden), "cases": [{"profile": str(profile), "recordings": [str(RECORDING)], "max_frames": 35}]}))
    return profile, golden, manifest


def test_update_then_pass_then_regression_fails(setup, tmp_path):
    profile, golden, manifest = setup
    out = run_navaid("regress", "--all", "--manifest", str(manifest), "--update", timeout=600)
    assert out.returncode == 0, out.stderr
    metrics = yaml.safe_load((golden / "odo_tum_fr1_rpy" / "metrics.yaml").read_text())
    assert metrics["frames"] == 35 and 0 < metrics["trajectory.ate_rmse_m"] < 0.05

    out = run_navaid("regress", str(profile), "--manifest", str(manifest), "--junit", str(tmp_path / "j.xml"), timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "PASS  odo_tum_fr1_rpy" in out.stdout

    out = run_navaid("regress", str(profile), "--manifest", str(manifest), "--set", "estimators.0.residuals=intensity", "--junit", str(tmp_path / "k.xml"), timeout=600)
    assert out.returncode == 1
    assert "FAIL  odo_tum_fr1_rpy" in out.stdout
    assert "BAD trajectory.ate_rmse_m" in out.stdout and "golden" in out.stdout and "now" in out.stdout
    suite = ET.parse(tmp_path / "k.xml").getroot()
    assert suite.get("failures") == "1"
    assert "trajectory.ate_rmse_m" in suite.find("testcase/failure").text


def test_missing_golden_fails_and_unknown_profile_needs_recording(setup, tmp_path):
    profile, golden, manifest = setup
    out = run_navaid("regress", str(profile), "--manifest", str(manifest), timeout=600)
    assert out.returncode == 1 and "not in the golden metrics" in out.stdout
    other = tmp_path / "other.yaml"
    other.write_text(profile.read_text())
    out = run_navaid("regress", str(other), "--manifest", str(manifest))
    assert out.returncode == 2 and "give --recording" in out.stderr


def _sweep(profile, golden, **kw):
    cases = [ManifestCase(profile=str(profile), recordings=[str(RECORDING)], max_frames=12)]
    replays = plan_replays(cases, sweeps=["estimators.0.residuals=both,inverse-depth", "estimators.0.student_t_nu=5,8"])
    assert len(replays) == 4
    outcome = run_regress(replays, golden, update=True, **kw)
    return {r.replay.id: r.metrics for r in outcome.results}


def test_process_pool_and_dask_cluster_give_the_local_metrics(setup, tmp_path):
    distributed = pytest.importorskip("dask.distributed", reason="needs the navaid[cluster] extra")
    profile, _, _ = setup
    local = _sweep(profile, tmp_path / "g1")
    pooled = _sweep(profile, tmp_path / "g2", jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        clustered = _sweep(profile, tmp_path / "g3", cluster=cluster.scheduler_address)
    assert local == pooled == clustered
    assert len({m["trajectory.ate_rmse_m"] for m in local.values()}) > 1  # the sweep changes things


def test_format_and_junit_of_a_passing_outcome(setup, tmp_path):
    profile, golden, _ = setup
    replays = plan_replays([ManifestCase(profile=str(profile), recordings=[str(RECORDING)], max_frames=5)])
    run_regress(replays, golden, update=True)
    outcome = run_regress(replays, golden)
    assert outcome.ok
    assert format_table(outcome, verbose=True).startswith("PASS  odo_tum_fr1_rpy")
    write_junit(outcome, tmp_path / "ok.xml")
    assert ET.parse(tmp_path / "ok.xml").getroot().get("failures") == "0"


def test_shipped_manifest_is_valid():
    manifest = Manifest.load(ROOT / "profiles" / "regress" / "manifest.yaml")
    for case in manifest.cases:
        assert (ROOT / case.profile).exists(), case.profile
