"""The CRC paper's Table I: final position error (FPE, % of path length) of dead reckoning (DR)
and of the pose-graph optimisation (PGO) on looped walks, and the error reduction
ER = FPE_DR − FPE_PGO (percentage points, as the paper's table computes it), per group
(I: feature-rich, II: feature-sparse) with its mean and standard deviation.

:func:`table_one` builds it from per-loop FPEs; ``navaid vro table1`` builds it from run folders
that hold ``trajectory.tum`` (PGO), ``trajectory_dead_reckoning.tum`` (DR) and
``groundtruth.tum``.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import click
import numpy as np

__all__ = ["table_one", "format_table_one", "loop_row", "vro_group"]


def loop_row(run_dir: Path, sparse: bool) -> dict:
    """Table I row of one run folder: FPE of DR and PGO against its ground truth."""
    from navaid.metrics.trajectory import fpe
    from navaid.tum import read_trajectory

    gt = read_trajectory(run_dir / "groundtruth.tum")
    p = gt[1][:, :3, 3]
    return {
        "run": str(run_dir),
        "sparse": sparse,
        "length_m": float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))),
        "fpe_dr": fpe(read_trajectory(run_dir / "trajectory_dead_reckoning.tum"), gt),
        "fpe_pgo": fpe(read_trajectory(run_dir / "trajectory.tum"), gt),
    }


def table_one(rows: list[dict]) -> dict:
    """``{"loops": rows with "er", "groups": {"I"|"II": {mean_er, std_er, pgo_better_everywhere}}}``
    from rows with ``sparse`` (bool), ``fpe_dr`` and ``fpe_pgo`` (%)."""
    out: dict = {"loops": [{**row, "er": row["fpe_dr"] - row["fpe_pgo"]} for row in rows], "groups": {}}
    for group, sparse in (("I", False), ("II", True)):
        ers = [r["er"] for r in out["loops"] if r["sparse"] == sparse]
        if ers:
            out["groups"][group] = {
                "mean_er": statistics.fmean(ers),
                "std_er": statistics.stdev(ers) if len(ers) > 1 else 0.0,
                "pgo_better_everywhere": all(e > 0 for e in ers),
            }
    return out


def format_table_one(table: dict) -> str:
    """Table I as text, one loop per line, then each group's mean and standard deviation of ER."""
    lines = [f"{'group':5} {'loop':24} {'len m':>6} {'DR %':>6} {'PGO %':>6} {'ER':>6}"]
    for r in table["loops"]:
        name = r.get("scene") or Path(r.get("run", "")).name
        lines.append(f"{'II' if r['sparse'] else 'I':5} {name[:24]:24} {r['length_m']:6.1f} {r['fpe_dr']:6.2f} {r['fpe_pgo']:6.2f} {r['er']:6.2f}")
    for g, s in table["groups"].items():
        lines.append(f"group {g}: mean ER {s['mean_er']:.2f}, std {s['std_er']:.2f}, PGO better on every loop: {s['pgo_better_everywhere']}")
    return "\n".join(lines)


@click.group("vro")
def vro_group() -> None:
    """Tools of the vro-ficp estimator."""


@vro_group.command("table1")
@click.option("--rich", "rich", multiple=True, type=click.Path(file_okay=False, exists=True), help="Run folder of a loop in a feature-rich scene (Group I); repeatable.")
@click.option("--sparse", "sparse", multiple=True, type=click.Path(file_okay=False, exists=True), help="Run folder of a loop in a feature-sparse scene (Group II); repeatable.")
@click.option("--json", "as_json", is_flag=True, help="Print the table as one JSON line.")
def table1(rich: tuple[str, ...], sparse: tuple[str, ...], as_json: bool) -> None:
    """The CRC paper's Table I (FPE of dead reckoning vs PGO, error reduction) from vro-ficp run
    folders (each with trajectory.tum, trajectory_dead_reckoning.tum and groundtruth.tum)."""
    if not rich and not sparse:
        raise click.UsageError("give at least one run folder with --rich or --sparse")
    rows = [loop_row(Path(d), False) for d in rich] + [loop_row(Path(d), True) for d in sparse]
    table = table_one(rows)
    click.echo(json.dumps(table) if as_json else format_table_one(table))
