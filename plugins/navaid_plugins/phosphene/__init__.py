"""Output plugin ``phosphene``: simulated prosthetic vision for the helmet (Pérez-Yus et al.
2017, §4, §5.2, Fig. 5) with the visualisation modes of RASPV.

Modules: :mod:`.phosphene_map` (maps: lattices, presets, CSV, noise/dropout), :mod:`.sprites`
(Gaussian sprite renderer), :mod:`.plucker` (§2 transforms and the §4.1 polygon–ray test),
:mod:`.virtual_camera` (the phosphene camera and image boxes), :mod:`.scene_view`,
:mod:`.floor_modes`, :mod:`.obstacle_modes`, :mod:`.image_modes`, :mod:`.modes` (the eight
modes), :mod:`.temporal` (persistence/fading), :mod:`.sinks`, :mod:`.panel`, :mod:`.mjpeg`
(outputs) and :mod:`.output` (the plugin class).
"""

from navaid import hookimpl

from .config import MODE_NAMES, PhospheneConfig
from .output import PhospheneOutput, PhospheneRenderer, build_map

__all__ = ["PhospheneOutput", "PhospheneConfig", "PhospheneRenderer", "build_map", "MODE_NAMES"]


@hookimpl
def navaid_register_plugins(register):
    register(PhospheneOutput)
