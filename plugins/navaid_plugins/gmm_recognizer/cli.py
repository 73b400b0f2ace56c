"""``navaid gmm train`` and ``navaid gmm eval``."""

from __future__ import annotations

import json
import shlex

import click
import numpy as np

from .gmm import CLASSES, REG_COVAR
from .model import SHIPPED_MODEL, load_model, save_model

#: Table II of Ye et al. 2016: success rates on Type I and Type II data.
TABLE_II = {
    "stairway": (0.967, 0.900), "parallelepiped": (1.000, 0.933), "hallway": (1.000, 1.000),
    "doorway": (0.933, 0.867), "table": (1.000, 0.967), "monitor": (0.900, 0.800),
    "wall": (1.000, 1.000), "ground": (1.000, 1.000),
}


def _ints(text: str) -> list[int]:
    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a comma-separated list of integers") from None


def train_command_line(out: str, seeds: list[int], n_scenes: int, modes: list[str], threshold: float, outliers: float,
                       reg_covar: float) -> str:
    """The ``navaid gmm train`` command that reproduces a model, every option spelled out (so it
    does not depend on the defaults of the day); ``out`` as given (relative to the checkout root
    for the shipped model)."""
    args = ["--out", out, "--seeds", ",".join(map(str, seeds)), "--scenes", str(n_scenes),
            "--modes", ",".join(modes), "--threshold", f"{threshold:g}", "--outliers", f"{outliers:g}", "--reg-covar", f"{reg_covar:g}"]
    return "navaid gmm train " + " ".join(shlex.quote(a) for a in args)


@click.group("gmm")
def gmm_group() -> None:
    """The CRC's GMM object recogniser (Ye et al. 2016 §V): train and evaluate."""


@gmm_group.command("train")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="model file to write (JSON)")
@click.option("--seeds", default="0,1", show_default=True, help="Type I view seeds (comma-separated; 0 = the training views)")
@click.option("--scenes", "n_scenes", default=30, show_default=True, type=click.IntRange(1, 500), help="Type I scenes per class")
@click.option("--modes", default="tof,rgbd", show_default=True, help="sim modes to render (tof, rgbd)")
@click.option("--threshold", default=0.1, show_default=True, type=click.FloatRange(0.001, 1.0), help="relative mean change of p(x|λ) below which no component is added")
@click.option("--outliers", default=0.02, show_default=True, type=click.FloatRange(0.0, 0.2), help="share of the least likely training vectors set aside before p_min is taken")
@click.option("--reg-covar", default=REG_COVAR, show_default=True, type=click.FloatRange(1e-6, 0.1), help="variance added to every covariance's diagonal (the noise floor of the features)")
def train_command(out: str, seeds: str, n_scenes: int, modes: str, threshold: float, outliers: float, reg_covar: float) -> None:
    """Train the 8 O_k-GMMs on Type I sim scenes and write the model."""
    from .training import collect, train

    seed_list = _ints(seeds)
    mode_list = [m.strip() for m in modes.split(",") if m.strip()]
    data = collect(seed_list, n_scenes, mode_list)
    gmms = train(data, threshold, outlier_share=outliers, reg_covar=reg_covar)
    command = train_command_line(out, seed_list, n_scenes, mode_list, threshold, outliers, reg_covar)
    training = {
        "seeds": seed_list, "scenes_per_class": n_scenes, "modes": mode_list, "frames": data.frames,
        "threshold": threshold, "outlier_share": outliers, "reg_covar": reg_covar, "vectors": {c: g.n_train for c, g in gmms.items()}, "components": {c: g.M for c, g in gmms.items()},
    }
    save_model(out, gmms, command, training)
    click.echo(f"wrote {out}: " + ", ".join(f"{c} M={g.M} ({g.n_train} vectors)" for c, g in gmms.items()))


@gmm_group.command("eval")
@click.option("--model", "model_path", default=None, type=click.Path(exists=True, dir_okay=False), help="model file (default: the shipped model)")
@click.option("--seed", default=1, show_default=True, type=click.IntRange(0), help="seed of the Type II scene set (each seed draws a new set)")
@click.option("--scenes", "n_scenes", default=30, show_default=True, type=click.IntRange(1, 500), help="scenes per class and type (Table II: 30)")
@click.option("--mode", default="tof", show_default=True, type=click.Choice(["tof", "rgbd"]), help="sim mode")
@click.option("--type1-seed", default=0, show_default=True, type=click.IntRange(0), help="view seed of the Type I scenes (0 = the training views)")
@click.option("--json", "as_json", is_flag=True, help="print the rates as JSON on the last line")
def eval_command(model_path: str | None, seed: int, n_scenes: int, mode: str, type1_seed: int, as_json: bool) -> None:
    """Success rates per object type on Type I and Type II scenes (Table II)."""
    from .evaluation import success_rates

    classifier = load_model(model_path or SHIPPED_MODEL)
    r1 = success_rates(classifier, "type1", type1_seed, n_scenes, mode)
    r2 = success_rates(classifier, "type2", seed, n_scenes, mode)
    click.echo(f"{'object type':<16}{'Type I':>8}{'Type II':>9}{'paper I':>9}{'paper II':>10}")
    for c in CLASSES:
        p1, p2 = TABLE_II[c]
        click.echo(f"{c:<16}{r1.rates[c]:>8.3f}{r2.rates[c]:>9.3f}{p1:>9.3f}{p2:>10.3f}")
    click.echo(f"{'mean':<16}{r1.mean:>8.3f}{r2.mean:>9.3f}")
    click.echo(f"{n_scenes} scenes per class and type, mode {mode}, Type II seed {seed}; "
               f"CPU per frame median {np.median(r1.cpu_ms + r2.cpu_ms):.1f} ms")
    if as_json:
        click.echo(json.dumps({"type1": r1.rates, "type2": r2.rates}))
