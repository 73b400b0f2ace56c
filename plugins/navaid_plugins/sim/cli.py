"""``navaid sim ...``: export a sim scene's floorplan, dump a scene as YAML, list the scenes."""

from __future__ import annotations

import click
import yaml

__all__ = ["sim_group"]


@click.group("sim")
def sim_group() -> None:
    """Synthetic scenes of the `sim` sensor."""


@sim_group.command("floorplan")
@click.argument("scene")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed (as the sensor's `seed`).")
@click.option("--out", "out_file", type=click.Path(dir_okay=False), help="YAML file to write (default: print).")
def floorplan(scene: str, seed: int, out_file: str | None) -> None:
    """Write SCENE's floorplan: walls as 2D segments [[x0, y0], [x1, y1]] (m, world frame) and
    named destinations [x, y], plus the start pose [x, y, yaw rad]."""
    from .sensor import make_scene
    from .truth import SceneTruth

    plan = SceneTruth(make_scene(scene, seed)).floorplan
    text = yaml.safe_dump(plan, sort_keys=False, default_flow_style=None)
    if out_file:
        with open(out_file, "w") as fh:
            fh.write(text)
        click.echo(f"{out_file}: {len(plan['walls'])} walls, {len(plan['destinations'])} destinations")
    else:
        click.echo(text, nl=False)


@sim_group.command("export")
@click.argument("scene")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Scene seed.")
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False), help="Scene YAML file to write.")
def export(scene: str, seed: int, out_file: str) -> None:
    """Write SCENE (built-in or file) as a scene YAML file of exact boxes (editable; loads back
    with `scene: FILE`)."""
    from .scene_yaml import dump_scene
    from .sensor import make_scene

    with open(out_file, "w") as fh:
        yaml.safe_dump(dump_scene(make_scene(scene, seed)), fh, sort_keys=False, default_flow_style=None)
    click.echo(out_file)


@sim_group.command("scenes")
def scenes() -> None:
    """List the built-in scenes."""
    from .builtin import BUILTIN_SCENES

    for name in BUILTIN_SCENES:
        click.echo(name)
