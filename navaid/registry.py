"""Discovers plugin modules through the ``navaid`` entry-point group and registers their classes.

Loading is lazy and guarded. :meth:`Registry.load` only reads the entry points; a module is
imported when one of its plugins is asked for (a profile naming ``depthai`` imports the ``depthai``
entry point and nothing else), and every module is imported when a listing is asked for
(``navaid plugins``, the valid choices in an error message, the profile schema). A plugin is found
first in the entry point of the same name, then in all the others. A module that fails to import
(missing driver or library) is recorded as *unavailable* with its reason and the others still load.
The environment variable ``NAVAID_PLUGINS`` (comma-separated plugin names) restricts what is loaded.

Duplicate names: the plugin registered by the entry point of its own name wins; otherwise the one
whose entry point comes first in name order. The other is listed as unavailable, naming both.
"""

from __future__ import annotations

import importlib
import os
import traceback
from dataclasses import dataclass
from importlib import metadata
from types import ModuleType
from typing import Iterable

import pluggy

from . import hookspecs
from .plugin import KINDS, Plugin

__all__ = ["PluginInfo", "Registry", "PluginUnavailable", "ENTRY_POINT_GROUP", "get_registry"]

ENTRY_POINT_GROUP = "navaid"


class PluginUnavailable(LookupError):
    """A profile names a plugin that is unknown or failed to load."""


@dataclass
class PluginInfo:
    """What ``navaid plugins`` lists for one plugin.

    ``status`` is ``ok`` or ``unavailable``; ``error`` the reason when unavailable; ``source`` the
    entry point (``distribution: module``); ``cls`` the class when it loaded.
    """

    name: str
    kind: str
    status: str
    source: str
    version: str
    error: str = ""
    cls: type[Plugin] | None = None
    summary: str = ""
    #: name of the entry point that registered it ("" for modules given directly)
    entry_point: str = ""

    def to_json(self) -> dict[str, str]:
        return {
            "name": self.name,
            "kind": self.kind,
            "status": self.status,
            "error": self.error,
            "source": self.source,
            "version": self.version,
            "summary": self.summary,
        }


def _kind_of(cls: type) -> str:
    for kind, base in KINDS.items():
        if isinstance(cls, type) and issubclass(cls, base):
            return kind
    raise TypeError(f"{cls!r} is not a Sensor, Estimator, Scene or Output subclass")


def _summary(cls: type) -> str:
    doc = (cls.__doc__ or "").strip()
    return doc.splitlines()[0] if doc else ""


class Registry:
    """The loaded plugins. Build with :meth:`load` (entry points) or :meth:`from_modules`."""

    def __init__(self) -> None:
        self.pm = pluggy.PluginManager("navaid")
        self.pm.add_hookspecs(hookspecs)
        #: loaded plugins by (kind, name); a name is unique within its kind.
        self.plugins: dict[tuple[str, str], PluginInfo] = {}
        #: modules that failed to load, and rejected duplicates.
        self.load_errors: list[PluginInfo] = []
        self._only: set[str] | None = None
        #: entry points not imported yet, in name order
        self._pending: list[metadata.EntryPoint] = []

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def load(cls, only: Iterable[str] | None = None) -> Registry:
        """Read the ``navaid`` entry-point group; modules are imported when first needed.

        ``only`` (default: ``NAVAID_PLUGINS`` from the environment) restricts loading to those
        plugin names; an entry point whose name is not among them is never imported.
        """
        reg = cls()
        if only is None and os.environ.get("NAVAID_PLUGINS", "").strip():
            only = os.environ["NAVAID_PLUGINS"].split(",")
        reg._only = {n.strip() for n in only if n.strip()} if only is not None else None
        eps = sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
        seen: set[tuple[str, str]] = set()
        for ep in eps:
            if (ep.name, ep.value) in seen:  # the same distribution found twice on sys.path
                continue
            seen.add((ep.name, ep.value))
            if reg._only is None or ep.name in reg._only:
                reg._pending.append(ep)
        return reg

    def _import_entry_point(self, ep: metadata.EntryPoint) -> None:
        dist = ep.dist.name if ep.dist is not None else "?"
        version = ep.dist.version if ep.dist is not None else ""
        source = f"{dist}: {ep.value}"
        try:
            module = ep.load()
        except BaseException as exc:  # noqa: BLE001 - any import failure is reported
            if isinstance(exc, KeyboardInterrupt):
                raise
            self._record_failure(ep.name, source, version, exc)
            return
        self.add_module(module, source=source, version=version, entry_point=ep.name)

    def _load_pending(self, name: str | None = None) -> None:
        """Import the pending entry point ``name``, or every pending one when ``name`` is None."""
        chosen = [ep for ep in self._pending if name is None or ep.name == name]
        self._pending = [ep for ep in self._pending if ep not in chosen]
        for ep in chosen:
            self._import_entry_point(ep)

    def load_all(self) -> Registry:
        """Import every entry point not imported yet (listings need them all)."""
        self._load_pending()
        return self

    @classmethod
    def from_modules(cls, *modules: ModuleType | str) -> Registry:
        """A registry of just these plugin modules (objects or dotted names): for tests."""
        reg = cls()
        for module in modules:
            if isinstance(module, str):
                module = importlib.import_module(module)
            reg.add_module(module, source=f"module: {module.__name__}", version="")
        return reg

    def _record_failure(self, name: str, source: str, version: str, exc: BaseException) -> None:
        last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
        where = f" (at {last[0].filename}:{last[0].lineno})" if last else ""
        info = PluginInfo(
            name=name,
            kind="?",
            status="unavailable",
            source=source,
            version=version,
            error=f"{type(exc).__name__}: {exc}{where}",
        )
        self.load_errors.append(info)

    def add_module(self, module: ModuleType, source: str, version: str = "", entry_point: str = "") -> None:
        """Register the plugin classes of one module through its ``navaid_register_plugins``."""
        self.pm.register(module, name=f"{source}")
        impls = [
            impl
            for impl in self.pm.hook.navaid_register_plugins.get_hookimpls()
            if impl.plugin is module
        ]

        registered: list[type[Plugin]] = []

        def register(plugin_cls: type[Plugin]) -> None:
            registered.append(plugin_cls)
            self.add_class(plugin_cls, source=source, version=version, entry_point=entry_point)

        name = module.__name__.rsplit(".", 1)[-1]
        for impl in impls:
            try:
                impl.function(register=register)
            except Exception as exc:  # noqa: BLE001 - a broken register() is reported
                self._record_failure(name, source, version, exc)
        has_commands = any(i.plugin is module for i in self.pm.hook.navaid_register_commands.get_hookimpls())
        if not registered and not has_commands:
            self._record_failure(
                name, source, version,
                LookupError(f"module {module.__name__} implements neither navaid_register_plugins nor navaid_register_commands"),
            )

    def add_class(self, plugin_cls: type[Plugin], source: str, version: str = "", entry_point: str = "") -> None:
        """Register one plugin class; a duplicate name is rejected with both sources named
        (the entry point of the plugin's own name wins, else the first registered)."""
        kind = _kind_of(plugin_cls)
        name = plugin_cls.name
        if not name:
            raise TypeError(f"{plugin_cls.__qualname__} has no `name`")
        if self._only is not None and name not in self._only:
            return
        new = PluginInfo(
            name=name,
            kind=kind,
            status="ok",
            source=source,
            version=version,
            cls=plugin_cls,
            summary=_summary(plugin_cls),
            entry_point=entry_point,
        )
        previous = self.plugins.get((kind, name))
        if previous is not None:
            keep, reject = previous, new
            if entry_point == name and previous.entry_point != name:
                keep, reject = new, previous
            self.plugins[(kind, name)] = keep
            self.load_errors.append(
                PluginInfo(
                    name=name,
                    kind=kind,
                    status="unavailable",
                    source=reject.source,
                    version=reject.version,
                    error=(
                        f"duplicate plugin name {name!r}: registered by {keep.source} "
                        f"and again by {reject.source}; the latter is rejected"
                    ),
                )
            )
            return
        self.plugins[(kind, name)] = new

    # -- queries ---------------------------------------------------------------------------
    def available(self, kind: str | None = None) -> dict[str, type[Plugin]]:
        """Plugin classes by name, optionally of one kind (imports every module)."""
        self.load_all()
        return {
            n: i.cls
            for (k, n), i in sorted(self.plugins.items(), key=lambda item: item[0][1])
            if i.cls is not None and (kind is None or k == kind)
        }

    def classes(self) -> list[type[Plugin]]:
        """Every plugin class (all kinds; imports every module)."""
        self.load_all()
        return [i.cls for i in self.plugins.values() if i.cls is not None]

    def listing(self) -> list[PluginInfo]:
        """Every plugin and every load failure, for ``navaid plugins``."""
        self.load_all()
        rows = list(self.plugins.values()) + self.load_errors
        return sorted(rows, key=lambda i: (i.name, i.status != "ok", i.kind))

    def info(self, name: str, kind: str | None = None) -> PluginInfo | None:
        """What is known of ``name``: the plugin of that kind, else one of another kind, else the
        load failure of an entry point of that name; None when nothing is known.

        Imports the entry point named ``name`` first, and every other one only when that does not
        provide it."""
        found = self._lookup(name, kind)
        if found is None or found.status != "ok" or (kind is not None and found.kind != kind):
            self._load_pending(name)
            found = self._lookup(name, kind)
        if found is None or found.status != "ok" or (kind is not None and found.kind != kind):
            self.load_all()
            found = self._lookup(name, kind)
        return found

    def _lookup(self, name: str, kind: str | None) -> PluginInfo | None:
        if kind is not None and (kind, name) in self.plugins:
            return self.plugins[(kind, name)]
        for (_, n), info in self.plugins.items():
            if n == name:
                return info
        return next((e for e in self.load_errors if e.name == name), None)

    def get(self, name: str, kind: str | None = None) -> type[Plugin]:
        """The class named ``name`` (of ``kind``); :class:`PluginUnavailable` with the reason otherwise."""
        info = self.info(name, kind)
        if info is None:
            raise PluginUnavailable(f"unknown plugin {name!r}")
        if info.status != "ok" or info.cls is None:
            raise PluginUnavailable(f"plugin {name!r} is unavailable: {info.error}")
        if kind is not None and info.kind != kind:
            raise PluginUnavailable(f"plugin {name!r} is a {info.kind}, not a {kind}")
        return info.cls

    def register_commands(self, cli) -> None:
        """Let every module add its CLI subcommands (``navaid_register_commands``)."""
        self.load_all()
        for impl in self.pm.hook.navaid_register_commands.get_hookimpls():
            try:
                impl.function(cli=cli)
            except Exception as exc:  # noqa: BLE001 - a broken command hook must not break the CLI
                self._record_failure(getattr(impl.plugin, "__name__", "?"), impl.plugin_name, "", exc)


_DEFAULT: Registry | None = None


def get_registry(reload: bool = False) -> Registry:
    """The process-wide registry loaded from entry points (cached)."""
    global _DEFAULT
    if _DEFAULT is None or reload:
        _DEFAULT = Registry.load()
    return _DEFAULT
