"""The hooks a navaid plugin module implements.

A plugin module is any importable module named by an entry point in the ``navaid`` group, e.g. in
its ``pyproject.toml``::

    [project.entry-points.navaid]
    my-sensor = "my_package.my_sensor"

The module implements one or both hooks below, each marked with :data:`navaid.hookimpl`. Built-in
plugins arrive through the same entry points. Every hook here must have a docstring (tested).
"""

from __future__ import annotations

from typing import Callable

import click
import pluggy

from .plugin import Plugin

#: Marks a hook specification (used by navaid itself).
hookspec = pluggy.HookspecMarker("navaid")
#: Marks a hook implementation in a plugin module: ``@navaid.hookimpl``.
hookimpl = pluggy.HookimplMarker("navaid")


@hookspec
def navaid_register_plugins(register: Callable[[type[Plugin]], None]) -> None:
    """Register plugin classes.

    Call ``register(PluginClass)`` once for each :class:`~navaid.plugin.Sensor`,
    :class:`~navaid.plugin.Estimator`, :class:`~navaid.plugin.Scene` or
    :class:`~navaid.plugin.Output` subclass the module offers. The class needs a kebab-case
    ``name`` unique within its kind (a sensor and an output may share one, like ``remote``); a
    name already taken is rejected and both sources are named in ``navaid plugins``.
    """


@hookspec
def navaid_register_commands(cli: click.Group) -> None:
    """Add CLI subcommands that belong to a plugin.

    ``cli`` is the ``navaid`` click group: decorate new commands with ``@cli.command()`` or add
    groups with ``@cli.group()`` (``navaid gmm train``, ``navaid cane-emulator``). Commands should
    import their heavy libraries inside the command function so ``navaid --help`` stays fast.
    """
