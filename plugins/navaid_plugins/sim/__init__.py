"""Sensor plugin ``sim``: synthetic indoor scenes ray-cast with Open3D, with ground truth.

Modules: :mod:`.scene` (the scene model), :mod:`.builders` (walls, doorways, furniture,
stairs), :mod:`.builtin` (the built-in scenes), :mod:`.scene_yaml` (scene files),
:mod:`.textures`, :mod:`.render` (Open3D ray casting + shading), :mod:`.noise` (Kinect and
SR4000 models), :mod:`.truth` (free-space polygon, obstacles, floorplan), :mod:`.trajectory`
(walks, head motion, IMU), :mod:`.walker` (the closed-loop walker), :mod:`.sensor` (the plugin)
and :mod:`.cli` (``navaid sim ...``). See ``docs/sim.md``.
"""

from __future__ import annotations

from navaid import hookimpl

from .sensor import SimConfig, SimSensor, make_scene

__all__ = ["SimSensor", "SimConfig", "make_scene"]


@hookimpl
def navaid_register_plugins(register):
    register(SimSensor)


@hookimpl
def navaid_register_commands(cli):
    from .cli import sim_group

    cli.add_command(sim_group)
