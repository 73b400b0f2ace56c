"""The ``navaid`` command line.

Exit codes (also in ``navaid --help``): 0 success; 1 the run failed (sensor error, unreadable
recording) or a regression/check failed; 2 a usage, profile or pipeline error; 130 stopped by
SIGINT, 143 by SIGTERM (outputs flushed in both cases).
"""

from __future__ import annotations

import json
import logging
import signal
import sys
from pathlib import Path
from typing import Any

import click
import yaml

from .pipeline import Pipeline, PipelineError
from .profile import ProfileError, load_profile, profile_schema
from .registry import PluginUnavailable, get_registry

EXIT_CODES = """\b
Exit codes:
  0    success
  1    the run failed (sensor error, unreadable recording) or a check failed
  2    usage, profile or pipeline error (one line per problem: file:line:col)
  130  stopped by SIGINT (Ctrl-C), outputs flushed
  143  stopped by SIGTERM, outputs flushed
"""


class NavaidGroup(click.Group):
    """Adds the plugins' subcommands (``navaid_register_commands``) on first use."""

    _plugins_added = False

    def _add_plugin_commands(self) -> None:
        if not NavaidGroup._plugins_added:
            NavaidGroup._plugins_added = True
            get_registry().register_commands(self)

    def list_commands(self, ctx: click.Context) -> list[str]:
        self._add_plugin_commands()
        return super().list_commands(ctx)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        command = super().get_command(ctx, cmd_name)
        if command is None:
            self._add_plugin_commands()
            command = super().get_command(ctx, cmd_name)
        return command


def _fail(message: str, code: int = 2) -> None:
    click.echo(message, err=True)
    sys.exit(code)


def _setup_logging(verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    logging.basicConfig(level=level, format="navaid: %(levelname)s: %(name)s: %(message)s", stream=sys.stderr)


def load(profile_path: str, overrides: tuple[str, ...] = (), recording: str | None = None):
    """Load a profile the way every command does: ``--recording`` replaces the sensor.
    Profile errors exit with code 2, one line per problem."""
    sets = list(overrides)
    if recording is not None:
        sets.insert(0, "sensor=" + json.dumps({"plugin": "recording", "path": str(recording)}))
    try:
        return load_profile(profile_path, get_registry(), overrides=sets)
    except ProfileError as exc:
        _fail(str(exc))


def build(profile, out_dir: Path | None, mode: str | None) -> Pipeline:
    try:
        return Pipeline.build(profile, get_registry(), out_dir=out_dir, mode=mode)
    except (PipelineError, PluginUnavailable) as exc:
        _fail(f"{profile.source}: {exc}")
    except Exception as exc:  # noqa: BLE001 - a plugin constructor rejected its config
        _fail(f"{profile.source}: cannot set up the pipeline: {type(exc).__name__}: {exc}", 2)


class _Signals:
    """SIGINT/SIGTERM ask the runner to stop; restored on exit."""

    def __init__(self, runner):
        self.runner = runner
        self.received: int | None = None

    def __enter__(self):
        def handler(signum, _frame):
            if self.received is not None:  # a second signal: stop waiting
                raise KeyboardInterrupt
            self.received = signum
            logging.getLogger("navaid").warning("stopping (signal %d): flushing outputs", signum)
            self.runner.stop()

        self._old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def _progress(sensor, enabled: bool):
    """A tqdm bar (frames, fps, ETA) on a terminal; nothing in pipes."""
    if not enabled or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=sensor.expected_frames(), unit="frame", dynamic_ncols=True, file=sys.stderr)
    return bar, lambda n: bar.update(1)


def execute(pipeline: Pipeline, out_dir: Path | None, mode: str, max_frames: int | None, show_progress: bool = True):
    """Run a built pipeline with signal handling and a progress bar; returns (result, exit)."""
    from .scheduler import Runner

    profile = pipeline.profile
    bar, tick = _progress(pipeline.sensor, show_progress and mode == "offline")
    runner = Runner(
        pipeline,
        out_dir=out_dir,
        mode=mode,
        max_frames=max_frames,
        rate=profile.run.rate,
        write_state=profile.run.write_state,
        progress=tick,
    )
    with _Signals(runner) as signals:
        result = runner.run()
    if bar is not None:
        bar.close()
    code = result.exit_code
    if signals.received is not None:
        code = 128 + signals.received
    return result, code


@click.group(cls=NavaidGroup, epilog=EXIT_CODES, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="navaid")
@click.option("-v", "--verbose", count=True, help="More log output (debug).")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and errors.")
def cli(verbose: int, quiet: bool) -> None:
    """navaid: a perception pipeline for navigation aids for blind people.

    A profile (YAML) picks a sensor, estimators, scene plugins and outputs; `navaid run` runs it
    on a device or a recording and writes report.json, state.jsonl and trajectory.tum.
    """
    _setup_logging(verbose, quiet)


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--recording", type=click.Path(exists=True), help="Replace the profile's sensor by the `recording` sensor on this path (TUM folder, image folder, .mcap, SR4000 export).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="runs/latest", show_default=True, help="Folder for report.json, state.jsonl, trajectory.tum and the outputs' files.")
@click.option("--mode", type=click.Choice(["offline", "realtime"]), help="Override the profile's run.mode.")
@click.option("--max-frames", type=click.IntRange(min=1), help="Stop after N frames.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a profile value, e.g. --set scene.1.voxel_size=0.05 (repeatable; VALUE is YAML).")
@click.option("--no-progress", is_flag=True, help="No progress bar even on a terminal.")
def run(profile: str, recording: str | None, out_dir: str, mode: str | None, max_frames: int | None, sets: tuple[str, ...], no_progress: bool) -> None:
    """Run PROFILE and write its results into --out."""
    prof = load(profile, sets, recording)
    mode = mode or prof.run.mode
    out = Path(out_dir)
    pipeline = build(prof, out, mode)
    result, code = execute(pipeline, out, mode, max_frames or prof.run.max_frames, not no_progress)
    r = result.report
    fps = f"{r['fps']:.1f} fps" if r["fps"] else "- fps"
    errors = sum(r["error_counts"].values())
    click.echo(
        f"{r['profile']}: {r['frames']} frames ({r['dropped']} dropped), {fps}, {errors} plugin errors -> {out}/report.json",
        err=True,
    )
    if r["sensor_error"]:
        click.echo(f"error: the sensor failed: {r['sensor_error']}", err=True)
    sys.exit(code)


@cli.command("plugins")
@click.option("--json", "as_json", is_flag=True, help="A JSON list of {name, kind, status, error, source, version}.")
def plugins_cmd(as_json: bool) -> None:
    """List installed plugins with their status (ok or unavailable, with the reason)."""
    rows = get_registry().listing()
    if as_json:
        click.echo(json.dumps([r.to_json() for r in rows], indent=2))
        return
    width = max((len(r.name) for r in rows), default=4)
    for r in rows:
        line = f"{r.name:<{width}}  {r.kind:<9}  {r.status:<11}  {r.source}"
        if r.status != "ok":
            line += f"\n{'':<{width}}  -> {r.error}"
        elif r.summary:
            line += f"\n{'':<{width}}     {r.summary}"
        click.echo(line)


@cli.group("profile")
def profile_group() -> None:
    """Validate, show (resolved) or describe profiles."""


@profile_group.command("validate")
@click.argument("profiles", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override values as `navaid run` does.")
def profile_validate(profiles: tuple[str, ...], sets: tuple[str, ...]) -> None:
    """Check PROFILES: schema, plugin names, and the pipeline's data flow. Exit 2 on a problem."""
    problems = []
    for path in profiles:
        try:
            prof = load_profile(path, get_registry(), overrides=list(sets))
            Pipeline.build(prof, get_registry(), out_dir=None)
            click.echo(f"{path}: ok")
        except ProfileError as exc:
            problems += exc.problems
        except (PipelineError, PluginUnavailable) as exc:
            problems += [f"{path}: {line}" for line in str(exc).splitlines()]
        except Exception as exc:  # noqa: BLE001 - a plugin constructor rejected its config
            problems.append(f"{path}: cannot set up the pipeline: {type(exc).__name__}: {exc}")
    if problems:
        _fail("\n".join(problems))


@profile_group.command("show")
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override values as `navaid run` does.")
def profile_show(profile: str, sets: tuple[str, ...]) -> None:
    """Print PROFILE resolved: `extends` merged, overrides applied, defaults filled in."""
    prof = load(profile, sets)
    click.echo(yaml.safe_dump(prof.to_dict(), sort_keys=False), nl=False)


@profile_group.command("schema")
def profile_schema_cmd() -> None:
    """Print the JSON Schema of profiles for the installed plugins."""
    click.echo(json.dumps(profile_schema(get_registry()), indent=2))


@cli.command()
@click.argument("profile", type=click.Path(dir_okay=False))
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False), help="The .mcap file to write.")
@click.option("--max-frames", type=click.IntRange(min=1), help="Stop after N frames.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override profile values.")
def record(profile: str, out_file: str, max_frames: int | None, sets: tuple[str, ...]) -> None:
    """Record PROFILE's sensor into a native MCAP recording (lossless depth)."""
    import os

    from .plugin import RunContext
    from .recording import RecordingOutput

    prof = load(profile, sets)
    target = Path(out_file)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _fail(f"{out_file}: cannot create its folder: {exc}", 1)
    if not os.access(target.parent, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        _fail(f"{out_file}: not writable", 1)
    sensor_only = prof.model_copy(update={"estimators": [], "scene": [], "outputs": []})
    pipeline = build(sensor_only, None, prof.run.mode)
    recorder = RecordingOutput(
        target,
        profile=prof.to_dict(),
        streams=tuple(pipeline.sensor.provides),
        context=RunContext(mode=prof.run.mode, profile=prof.to_dict()),
    )
    pipeline.outputs.append(recorder)
    pipeline.labels[id(recorder)] = "recorder"
    result, code = execute(pipeline, None, prof.run.mode, max_frames or prof.run.max_frames)
    click.echo(f"recorded {recorder.frames_written} frames -> {out_file}", err=True)
    if result.report["sensor_error"]:
        click.echo(f"error: the sensor failed: {result.report['sensor_error']}", err=True)
    sys.exit(code)


@cli.command()
@click.argument("source", type=click.Path(exists=True))
@click.argument("dest", type=click.Path(dir_okay=False))
@click.option("--max-frames", type=click.IntRange(min=1), help="Convert only the first N frames.")
@click.option("--start", type=click.IntRange(min=0), default=0, help="Skip the first N frames.")
@click.option("--color-format", type=click.Choice(["png", "jpeg"]), default="png", show_default=True, help="Colour encoding (jpeg is lossy and compact; depth is always lossless).")
def convert(source: str, dest: str, max_frames: int | None, start: int, color_format: str) -> None:
    """Convert a recording (TUM folder, image folder, SR4000 export) into native MCAP."""
    from .plugin import SensorError
    from .recording import convert_recording

    try:
        n = convert_recording(Path(source), Path(dest), start=start, max_frames=max_frames, color_format=color_format)
    except ProfileError as exc:
        _fail(f"{source}: {exc}", 2)
    except (SensorError, PluginUnavailable, ValueError, OSError) as exc:
        _fail(f"{source}: {exc}", 1)
    click.echo(f"converted {n} frames -> {dest}", err=True)


@cli.group("eval")
def eval_group() -> None:
    """Evaluate results against ground truth."""


@eval_group.command("trajectory")
@click.argument("estimate", type=click.Path(exists=True, dir_okay=False))
@click.argument("groundtruth", type=click.Path(exists=True, dir_okay=False))
@click.option("--baseline", type=click.Path(exists=True, dir_okay=False), help="A second estimate to compare with (e.g. vro-ficp's trajectory_dead_reckoning.tum against the optimised trajectory.tum): both are evaluated and the error reduction is reported, as in the CRC paper's Table I.")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as one JSON line.")
@click.option("--plot", type=click.Path(dir_okay=False), help="Write a PNG: the trajectories from the top, and the error over time.")
@click.option("--delta", type=float, default=1.0, show_default=True, help="RPE pose-pair spacing in seconds.")
def eval_trajectory(estimate: str, groundtruth: str, baseline: str | None, as_json: bool, plot: str | None, delta: float) -> None:
    """ATE RMSE (after SE(3) Umeyama alignment), RPE (m/s, deg/s) and FPE (% of path length) of
    ESTIMATE vs GROUNDTRUTH (TUM files; poses associated within 20 ms).

    With --baseline, the same for the baseline and, per metric, the error reduction of ESTIMATE
    over it in % (positive: ESTIMATE is better). The JSON line is then
    {"estimate": {...}, "baseline": {...}, "reduction_percent": {...}}."""
    from .metrics.trajectory import error_reduction, evaluate, plot_evaluation
    from .tum import read_trajectory

    try:
        est = read_trajectory(estimate)
        gt = read_trajectory(groundtruth)
        result = evaluate(est, gt, delta=delta)
        base = read_trajectory(baseline) if baseline else None
        base_result = evaluate(base, gt, delta=delta) if base is not None else None
    except ValueError as exc:
        _fail(str(exc), 1)
    if plot:
        plot_evaluation(est, gt, result, Path(plot), baseline=(base, base_result) if base is not None else None)

    def shown(value) -> str:
        return "-" if value is None else f"{value:.4f}" if isinstance(value, float) else str(value)

    if base_result is None:
        if as_json:
            click.echo(json.dumps(result.to_json()))
        else:
            for key, value in result.to_json().items():
                click.echo(f"{key:>24}: {shown(value)}")
        return
    reduction = error_reduction(result, base_result)
    if as_json:
        click.echo(json.dumps({"estimate": result.to_json(), "baseline": base_result.to_json(), "reduction_percent": reduction}))
        return
    click.echo(f"{'':>24}  {'estimate':>10}  {'baseline':>10}  {'reduction %':>11}")
    for key, value in result.to_json().items():
        cut = reduction.get(key)
        click.echo(f"{key:>24}  {shown(value):>10}  {shown(base_result.to_json()[key]):>10}  {shown(cut) if key in reduction else '':>11}")


@cli.command()
@click.argument("profiles", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--recording", "recordings", multiple=True, type=click.Path(exists=True), help="Replay on this recording instead of the manifest's (repeatable).")
@click.option("--all", "all_cases", is_flag=True, help="Every replay of the manifest.")
@click.option("--manifest", type=click.Path(dir_okay=False, exists=True), default="profiles/regress/manifest.yaml", show_default=True, help="The replays of the shipped profiles.")
@click.option("--golden", type=click.Path(file_okay=False), help="Golden folder (default: the manifest's).")
@click.option("--update", is_flag=True, help="Rewrite the goldens from this run.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True, help="Replays in parallel (one process each).")
@click.option("--cluster", metavar="tcp://HOST:PORT", help="Run the replays on a Dask distributed cluster (extra navaid[cluster]).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a value in every replayed profile.")
@click.option("--sweep", "sweeps", multiple=True, metavar="KEY=v1,v2", help="Replay once per value (repeatable: the product).")
@click.option("--junit", type=click.Path(dir_okay=False), help="Write a JUnit XML report.")
@click.option("-V", "--verbose-table", is_flag=True, help="Show every metric, not only the failing ones.")
def regress(profiles, recordings, all_cases, manifest, golden, update, jobs, cluster, sets, sweeps, junit, verbose_table):
    """Replay PROFILES (or --all) offline on their recordings, compare the metrics with the goldens
    within the tolerances in GOLDEN/tolerances.yaml, print a table; exit 1 on a regression."""
    from .regress import Manifest, format_table, plan_replays, run_regress, write_junit

    spec = Manifest.load(Path(manifest))
    if all_cases:
        cases = spec.cases
    else:
        if not profiles:
            _fail("give PROFILE... or --all")
        wanted = {Path(p).resolve() for p in profiles}
        cases = [c for c in spec.cases if Path(c.profile).resolve() in wanted]
        known = {Path(c.profile).resolve() for c in cases}
        from .regress import ManifestCase

        for p in profiles:
            if Path(p).resolve() not in known:
                if not recordings:
                    _fail(f"{p} is not in {manifest}; give --recording PATH")
                cases.append(ManifestCase(profile=p))
    try:
        replays = plan_replays(cases, list(recordings) or None, list(sets), list(sweeps))
    except ValueError as exc:
        _fail(str(exc))
    golden_dir = Path(golden or spec.golden)
    done = []

    def progress(result):
        done.append(result)
        click.echo(f"[{len(done)}/{len(replays)}] {result.replay.id}: {result.metrics.get('frames', 0)} frames", err=True)

    outcome = run_regress(replays, golden_dir, update=update, jobs=jobs, cluster=cluster, progress=progress)
    click.echo(format_table(outcome, verbose=verbose_table))
    if junit:
        write_junit(outcome, Path(junit))
    if update:
        click.echo(f"goldens updated in {golden_dir}", err=True)
    sys.exit(0 if outcome.ok else 1)


@cli.group("plugin")
def plugin_group() -> None:
    """Tools for plugin authors."""


@plugin_group.command("new")
@click.argument("name")
@click.option("--kind", required=True, type=click.Choice(["sensor", "estimator", "scene", "output"]), help="The plugin's kind.")
@click.option("--dir", "directory", type=click.Path(file_okay=False), default=".", show_default=True, help="Where to create the navaid-NAME package folder.")
def plugin_new(name: str, kind: str, directory: str) -> None:
    """Scaffold a pip-installable plugin package NAME (kebab-case): pyproject with the `navaid`
    entry point, the plugin class with a documented Config, and a test using navaid's pytest plugin."""
    from .scaffold import scaffold

    try:
        root = scaffold(name, kind, Path(directory))
    except (ValueError, FileExistsError) as exc:
        _fail(str(exc))
    click.echo(f"created {root} (pip install {root}; then `navaid plugins` lists {name!r})")


def main(argv: list[str] | None = None) -> Any:
    """Entry point of the ``navaid`` script."""
    return cli.main(args=argv, prog_name="navaid")


if __name__ == "__main__":
    main()
