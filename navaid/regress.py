"""Offline profile regression tests: ``navaid regress``.

Each *replay* runs one profile offline on one recording (the sensor replaced by the recording, or
the profile's own sensor for simulated scenes), optionally with ``--set`` overrides and one value of
each ``--sweep``. Its metrics are compared with golden values:

* ``frames``, ``plugin_errors``;
* ``trajectory.ate_rmse_m``, ``trajectory.rpe_trans_m_s``, ``trajectory.rpe_rot_deg_s`` when the run
  wrote trajectory.tum and groundtruth.tum;
* every plugin's ``metrics`` section of report.json, as ``<plugin>.<metric>`` (the ``truth-metrics``
  output scores free space, floor and Manhattan frame against the simulator's truth; recognised
  classes are lists compared exactly);
* ``phosphene.<frame>.changed``: the fraction of pixels whose gray level differs by more than 24
  (of 255) between the run's phosphene frames (``phosphenes/NNNNNN.png``, every
  ``image_every``-th) and the golden frames: a phosphene that moved, vanished or changed level.

The manifest (``profiles/regress/manifest.yaml``) lists the replays of the shipped profiles and how outputs
that need hardware are replaced. Goldens live in ``<golden>/<replay id>/`` (``metrics.yaml`` and
``phosphenes/``); tolerances in ``<golden>/tolerances.yaml``: ``{pattern: {abs: a, rel: r}}`` with
fnmatch patterns over metric names, the most specific (longest) match winning; a value passes when
``|value − golden| ≤ abs + rel·|golden|``; non-numbers must be equal.

Replays run in a local process pool (one replay per process, ``--jobs``) or, with
``--cluster tcp://HOST:8786``, as tasks on a Dask distributed cluster (extra ``navaid[cluster]``).
"""

from __future__ import annotations

import fnmatch
import itertools
import json
import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "Manifest",
    "ManifestCase",
    "Replay",
    "ReplayResult",
    "plan_replays",
    "run_replay",
    "compare",
    "run_regress",
    "write_junit",
]

PROFILE_SENSOR = "profile"


class ManifestCase(BaseModel):
    """One shipped profile and the recordings it is replayed on."""

    model_config = ConfigDict(extra="forbid")

    profile: str = Field(description="profile file, relative to the working directory")
    recordings: list[str] = Field(
        default_factory=lambda: [PROFILE_SENSOR],
        description="recordings to replay it on; `profile` keeps the profile's own sensor (sim scenes)",
    )
    set: list[str] = Field(default_factory=list, description="overrides (KEY=VALUE) that replace hardware outputs by file sinks or emulators")
    max_frames: int | None = Field(None, ge=1, description="frames per replay (None: the whole recording)")
    image_every: int = Field(10, ge=1, description="compare every n-th phosphene frame with the golden frames")


class Manifest(BaseModel):
    """``profiles/regress/manifest.yaml``."""

    model_config = ConfigDict(extra="forbid")

    golden: str = Field("tests/golden", description="golden folder, relative to the working directory")
    cases: list[ManifestCase] = Field(default_factory=list, description="the replays")

    @classmethod
    def load(cls, path: Path) -> Manifest:
        return cls.model_validate(yaml.safe_load(Path(path).read_text()) or {})


@dataclass(frozen=True)
class Replay:
    """One profile × recording × sweep combination; ``id`` names its golden folder."""

    id: str
    profile: str
    recording: str | None
    overrides: tuple[str, ...] = ()
    max_frames: int | None = None
    image_every: int = 10


@dataclass
class ReplayResult:
    """What a replay measured: ``metrics`` (name → value), ``images`` (name → PNG path in
    ``out_dir``), the exit code and the sensor error if any."""

    replay: Replay
    metrics: dict[str, Any]
    images: dict[str, str]
    out_dir: str
    exit_code: int
    error: str = ""


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("_")


def plan_replays(
    cases: list[ManifestCase],
    recordings: list[str] | None = None,
    overrides: list[str] = (),
    sweeps: list[str] = (),
) -> list[Replay]:
    """Expand cases × recordings × the product of every sweep (``KEY=v1,v2,...``) into replays.
    ``recordings`` given on the command line replace the manifest's."""
    sweep_axes: list[list[str]] = []
    for sweep in sweeps:
        key, sep, values = sweep.partition("=")
        if not sep or not key or not values:
            raise ValueError(f"--sweep {sweep}: expected KEY=v1,v2,...")
        sweep_axes.append([f"{key}={v}" for v in values.split(",")])
    replays = []
    for case in cases:
        for recording in recordings or case.recordings:
            for combo in itertools.product(*sweep_axes) if sweep_axes else [()]:
                rec = None if recording == PROFILE_SENSOR else recording
                name = Path(case.profile).stem + "@" + (Path(rec).stem if rec else "own-sensor")
                if combo:
                    name += "[" + ",".join(combo) + "]"
                replays.append(
                    Replay(
                        id=_slug(name),
                        profile=case.profile,
                        recording=rec,
                        overrides=tuple(case.set) + tuple(overrides) + tuple(combo),
                        max_frames=case.max_frames,
                        image_every=case.image_every,
                    )
                )
    return replays


def _read_gray(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as img:
        return np.asarray(img.convert("L"), dtype=np.float32)


def _flatten(prefix: str, data: dict[str, Any], out: dict[str, Any]) -> None:
    for key, value in data.items():
        name = f"{prefix}.{key}"
        if isinstance(value, dict):
            _flatten(name, value, out)
        else:
            out[name] = value


def run_replay(replay: Replay, work_dir: str, golden_dir: str | None = None) -> ReplayResult:
    """Run one replay offline into ``work_dir/<id>`` and measure it (in a worker process).

    With ``golden_dir``, phosphene frames are compared with ``golden_dir/<id>/phosphenes/`` there.
    """
    from .metrics.trajectory import evaluate
    from .profile import ProfileError
    from .testing import run_profile
    from .tum import read_trajectory

    out = Path(work_dir) / replay.id
    if out.exists():
        shutil.rmtree(out)
    try:
        result = run_profile(replay.profile, out_dir=out, overrides=list(replay.overrides), recording=replay.recording, mode="offline", max_frames=replay.max_frames)
    except ProfileError as exc:
        return ReplayResult(replay, {}, {}, str(out), 2, str(exc))
    report = result.report
    metrics: dict[str, Any] = {"frames": report["frames"], "plugin_errors": sum(report["error_counts"].values())}
    est, gt = out / "trajectory.tum", out / "groundtruth.tum"
    if est.exists() and gt.exists():
        try:
            m = evaluate(read_trajectory(est), read_trajectory(gt))
            metrics["trajectory.ate_rmse_m"] = m.ate_rmse_m
            if m.rpe_trans_m_s is not None:
                metrics["trajectory.rpe_trans_m_s"] = m.rpe_trans_m_s
                metrics["trajectory.rpe_rot_deg_s"] = m.rpe_rot_deg_s
        except ValueError:
            pass
    for label, section in report.get("plugins", {}).items():
        if isinstance(section.get("metrics"), dict):
            _flatten(label, section["metrics"], metrics)
    images: dict[str, str] = {}
    frames_dir = out / "phosphenes"
    if frames_dir.is_dir():
        for k, png in enumerate(sorted(frames_dir.glob("*.png"))):
            if k % replay.image_every:
                continue
            name = f"phosphene.{png.stem}"
            images[name] = str(png)
            golden_png = Path(golden_dir) / replay.id / "phosphenes" / png.name if golden_dir else None
            if golden_png is not None and golden_png.exists():
                a, b = _read_gray(png), _read_gray(golden_png)
                metrics[f"{name}.changed"] = float((np.abs(a - b) > CHANGED_GRAY_LEVELS).mean()) if a.shape == b.shape else 1.0
            else:
                metrics[f"{name}.changed"] = None
    return ReplayResult(replay, metrics, images, str(out), result.exit_code, report.get("sensor_error") or "")


# -- goldens and comparison -------------------------------------------------------------------

DEFAULT_TOLERANCE = {"abs": 1e-9, "rel": 0.0}
#: a pixel of a phosphene frame has changed when its gray level moved by more than this (of 255).
CHANGED_GRAY_LEVELS = 24


def load_tolerances(golden: Path) -> dict[str, dict[str, float]]:
    path = golden / "tolerances.yaml"
    if not path.exists():
        return {}
    return yaml.safe_load(path.read_text()) or {}


def tolerance_for(name: str, tolerances: dict[str, dict[str, float]]) -> dict[str, float]:
    """The tolerance of the longest pattern matching ``name`` (default: exact)."""
    matches = [p for p in tolerances if fnmatch.fnmatchcase(name, p)]
    if not matches:
        return DEFAULT_TOLERANCE
    return {**DEFAULT_TOLERANCE, **tolerances[max(matches, key=len)]}


@dataclass
class Check:
    """One metric compared with its golden value."""

    metric: str
    golden: Any
    value: Any
    ok: bool
    note: str = ""


def compare(metrics: dict[str, Any], golden: dict[str, Any], tolerances: dict[str, dict[str, float]]) -> list[Check]:
    """Compare every golden and every measured metric. Image metrics (``*.changed``) have golden 0."""
    checks = []
    for name in sorted(set(metrics) | set(golden)):
        value = metrics.get(name)
        if name.endswith(".changed"):
            tol = tolerance_for(name, tolerances)
            ok = value is not None and value <= tol["abs"]
            note = "no golden frame" if value is None else f"≤ {tol['abs']:g} of the pixels"
            checks.append(Check(name, 0.0, value, ok, note))
            continue
        if name not in golden:
            checks.append(Check(name, None, value, False, "not in the golden metrics (run with --update)"))
            continue
        expected = golden[name]
        if name not in metrics:
            checks.append(Check(name, expected, None, False, "missing in this run"))
            continue
        if isinstance(expected, (int, float)) and isinstance(value, (int, float)) and not isinstance(expected, bool):
            tol = tolerance_for(name, tolerances)
            bound = tol["abs"] + tol["rel"] * abs(expected)
            ok = math.isfinite(value) and abs(value - expected) <= bound
            checks.append(Check(name, expected, value, ok, f"±{bound:.4g}"))
        else:
            checks.append(Check(name, expected, value, expected == value, "equal"))
    return checks


def _golden_metrics(golden: Path, replay_id: str) -> dict[str, Any]:
    path = golden / replay_id / "metrics.yaml"
    if not path.exists():
        return {}
    return yaml.safe_load(path.read_text()) or {}


def update_golden(golden: Path, result: ReplayResult) -> None:
    """Rewrite the golden metrics and frames of one replay from its result."""
    folder = golden / result.replay.id
    if folder.exists():
        shutil.rmtree(folder)
    (folder / "phosphenes").mkdir(parents=True)
    metrics = {k: v for k, v in result.metrics.items() if not k.endswith(".changed")}
    (folder / "metrics.yaml").write_text(yaml.safe_dump(metrics, sort_keys=True))
    for path in result.images.values():
        shutil.copy2(path, folder / "phosphenes" / Path(path).name)


# -- running ----------------------------------------------------------------------------------


@dataclass
class RegressOutcome:
    """Per replay: its result and checks; ``ok`` when every check of every replay passed."""

    results: list[ReplayResult] = field(default_factory=list)
    checks: dict[str, list[Check]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return all(r.exit_code == 0 for r in self.results) and all(c.ok for cs in self.checks.values() for c in cs)


def _execute(replays: list[Replay], work: str, golden: str, jobs: int, cluster: str | None, progress) -> list[ReplayResult]:
    if cluster:
        from dask.distributed import Client

        with Client(cluster) as client:
            futures = client.map(run_replay, replays, work_dir=work, golden_dir=golden, pure=False)
            results = []
            for future in futures:
                results.append(future.result())
                progress(results[-1])
            return results
    if jobs <= 1 or len(replays) == 1:
        results = []
        for r in replays:
            results.append(run_replay(r, work, golden))
            progress(results[-1])
        return results
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"), max_tasks_per_child=1) as pool:
        futures = [pool.submit(run_replay, r, work, golden) for r in replays]
        results = []
        for future in futures:
            results.append(future.result())
            progress(results[-1])
        return results


def run_regress(
    replays: list[Replay],
    golden: Path,
    update: bool = False,
    jobs: int = 1,
    cluster: str | None = None,
    work_dir: Path | None = None,
    progress=lambda result: None,
) -> RegressOutcome:
    """Run the replays and compare them with the goldens (or rewrite the goldens)."""
    golden = Path(golden)
    tmp = None
    if work_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="navaid-regress-")
        work_dir = Path(tmp.name)
    try:
        results = _execute(replays, str(work_dir), str(golden), jobs, cluster, progress)
        outcome = RegressOutcome(results=results)
        tolerances = load_tolerances(golden)
        for result in results:
            if update and result.exit_code == 0:
                update_golden(golden, result)
                outcome.checks[result.replay.id] = [Check("golden", None, None, True, "updated")]
                continue
            outcome.checks[result.replay.id] = compare(result.metrics, _golden_metrics(golden, result.replay.id), tolerances)
        return outcome
    finally:
        if tmp is not None:
            tmp.cleanup()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(map(str, value)) + "]"
    return "-" if value is None else str(value)


def format_table(outcome: RegressOutcome, verbose: bool = False) -> str:
    """A readable table: one line per replay, then every failing (or, verbose, every) check."""
    lines = []
    for result in outcome.results:
        checks = outcome.checks.get(result.replay.id, [])
        failed = [c for c in checks if not c.ok]
        status = "PASS" if not failed and result.exit_code == 0 else "FAIL"
        lines.append(f"{status}  {result.replay.id}  ({len(checks) - len(failed)}/{len(checks)} metrics ok)")
        if result.exit_code:
            lines.append(f"      run failed (exit {result.exit_code}): {result.error}")
        for c in checks if verbose else failed:
            mark = "ok " if c.ok else "BAD"
            lines.append(f"      {mark} {c.metric:<44} golden {_fmt(c.golden):>12}  now {_fmt(c.value):>12}  ({c.note})")
    return "\n".join(lines)


def write_junit(outcome: RegressOutcome, path: Path) -> None:
    """JUnit XML: one test case per replay, a failure listing its failing metrics."""
    suite = ET.Element("testsuite", name="navaid-regress", tests=str(len(outcome.results)))
    failures = 0
    for result in outcome.results:
        case = ET.SubElement(suite, "testcase", classname=Path(result.replay.profile).stem, name=result.replay.id)
        bad = [c for c in outcome.checks.get(result.replay.id, []) if not c.ok]
        if bad or result.exit_code:
            failures += 1
            text = "\n".join(f"{c.metric}: golden {_fmt(c.golden)} now {_fmt(c.value)} ({c.note})" for c in bad)
            if result.exit_code:
                text = f"run failed (exit {result.exit_code}): {result.error}\n" + text
            ET.SubElement(case, "failure", message=f"{len(bad)} metrics outside tolerance").text = text
        props = ET.SubElement(case, "properties")
        for k, v in sorted(result.metrics.items()):
            ET.SubElement(props, "property", name=k, value=json.dumps(v))
    suite.set("failures", str(failures))
    ET.ElementTree(suite).write(path, encoding="utf-8", xml_declaration=True)
