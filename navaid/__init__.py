"""navaid: a headless, plugin-based perception pipeline for navigation aids for blind people.

The public API for plugin authors::

    from navaid import hookimpl, Sensor, Estimator, Scene, Output, PluginConfig, Frame, State

See ``docs/plugins.md`` and ``navaid.hookspecs``.
"""

from .hookspecs import hookimpl
from .plugin import (
    Estimator,
    Output,
    Plugin,
    PluginConfig,
    PluginError,
    RunContext,
    Scene,
    Sensor,
    SensorError,
)
from .state import (
    CaneStatus,
    Floor,
    Frame,
    FreeSpace,
    Guidance,
    ImuSample,
    Intrinsics,
    Obstacle,
    SceneObject,
    State,
    Tracking,
    WallPlane,
    Waypoint,
)

__version__ = "0.1.0"

__all__ = [
    "hookimpl",
    "Plugin",
    "PluginConfig",
    "PluginError",
    "RunContext",
    "Sensor",
    "SensorError",
    "Estimator",
    "Scene",
    "Output",
    "Frame",
    "State",
    "Intrinsics",
    "ImuSample",
    "Tracking",
    "Floor",
    "FreeSpace",
    "Obstacle",
    "SceneObject",
    "Waypoint",
    "WallPlane",
    "Guidance",
    "CaneStatus",
]
