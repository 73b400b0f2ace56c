"""Builds plugin instances from a validated profile and checks the pipeline as a whole."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from .plugin import Estimator, Output, Plugin, RunContext, Scene, Sensor
from .profile import Profile
from .registry import Registry
from .plugin_process import process_proxy
from .state import ALL_FIELDS

__all__ = ["Pipeline", "PipelineError", "check_dataflow"]


class PipelineError(ValueError):
    """The plugins of a profile do not fit together (a ``needs`` nothing upstream provides)."""


@dataclass
class Pipeline:
    """The plugin instances of one run, in order. ``labels`` name each instance in reports
    (the plugin name, with ``#2``, ``#3``... when a plugin appears more than once)."""

    sensor: Sensor
    estimators: list[Estimator] = field(default_factory=list)
    scene: list[Scene] = field(default_factory=list)
    outputs: list[Output] = field(default_factory=list)
    profile: Profile | None = None
    labels: dict[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        counts: dict[str, int] = {}
        for plugin in self.plugins():
            counts[plugin.name] = counts.get(plugin.name, 0) + 1
            n = counts[plugin.name]
            self.labels[id(plugin)] = plugin.name if n == 1 else f"{plugin.name}#{n}"

    def plugins(self) -> Iterator[Plugin]:
        yield self.sensor
        yield from self.estimators
        yield from self.scene
        yield from self.outputs

    def label(self, plugin: Plugin) -> str:
        return self.labels[id(plugin)]

    @classmethod
    def build(
        cls,
        profile: Profile,
        registry: Registry,
        out_dir: Path | None = None,
        mode: str | None = None,
    ) -> Pipeline:
        """Instantiate every plugin of ``profile`` (constructors only; nothing is opened) and
        check the data flow. Each instance gets its own :class:`RunContext`."""
        mode = mode or profile.run.mode
        resolved = profile.to_dict()

        def make(kind: str, config) -> Plugin:
            plugin_cls = registry.get(config.plugin, kind)
            context = RunContext(out_dir=out_dir, mode=mode, profile=resolved)
            return plugin_cls(config, context)

        pipeline = cls(
            sensor=make("sensor", profile.sensor),
            estimators=[make("estimator", c) for c in profile.estimators],
            scene=[make("scene", c) for c in profile.scene],
            outputs=[make("output", c) for c in profile.outputs],
            profile=profile,
        )
        check_dataflow(pipeline, registry)
        if profile.run.processes:
            pipeline = pipeline._in_processes(profile.run.processes)
        return pipeline

    def _in_processes(self, names: list[str]) -> Pipeline:
        """The same pipeline with the plugins labelled ``names`` replaced by proxies that run
        them in child processes (see :mod:`navaid.plugin_process`)."""
        labels = [self.label(p) for p in self.plugins()]
        unknown = [n for n in names if n not in labels]
        if unknown:
            raise PipelineError(
                f"run.processes names {', '.join(map(repr, unknown))}, which "
                f"{'is not a plugin' if len(unknown) == 1 else 'are not plugins'} of this profile "
                f"(its plugins: {', '.join(labels)})"
            )
        chosen = {id(p) for p in self.plugins() if self.label(p) in names}

        def swap(plugin: Plugin) -> Plugin:
            return process_proxy(plugin) if id(plugin) in chosen else plugin

        return Pipeline(
            sensor=swap(self.sensor),
            estimators=[swap(p) for p in self.estimators],
            scene=[swap(p) for p in self.scene],
            outputs=[swap(p) for p in self.outputs],
            profile=self.profile,
        )


def check_dataflow(pipeline: Pipeline, registry: Registry | None = None) -> None:
    """Every ``needs`` must be provided upstream; every declared field must be known.

    Raises :class:`PipelineError` naming the plugin, the missing field and, when the registry is
    given, plugins that provide it.
    """
    problems: list[str] = []
    provided: list[str] = []
    stages: list[tuple[str, Plugin]] = [("sensor", pipeline.sensor)]
    stages += [("estimator", p) for p in pipeline.estimators]
    stages += [("scene", p) for p in pipeline.scene]
    stages += [("output", p) for p in pipeline.outputs]
    for kind, plugin in stages:
        label = pipeline.label(plugin)
        for attr in ("needs", "uses", "provides"):
            for name in getattr(plugin, attr):
                if name not in ALL_FIELDS and "." not in name:
                    problems.append(
                        f"plugin {label!r} declares unknown state field {name!r} in `{attr}` "
                        f"(valid: {', '.join(ALL_FIELDS)}; custom fields contain a dot)"
                    )
        for name in plugin.needs:
            if name not in provided:
                hint = ""
                if registry is not None:
                    givers = sorted(
                        {c.name for c in registry.classes() if c.kind != "output" and name in c.provides}
                    )
                    if givers:
                        hint = f"; add one that provides it before it (e.g. {', '.join(givers)})"
                upstream = ", ".join(provided) or "nothing"
                problems.append(
                    f"{kind} plugin {label!r} needs {name!r}, which nothing upstream provides "
                    f"(upstream provides: {upstream}){hint}"
                )
        if kind != "output":
            provided += [p for p in plugin.provides if p not in provided]
    if problems:
        raise PipelineError("\n".join(problems))
