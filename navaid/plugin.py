"""Plugin base classes: :class:`Sensor`, :class:`Estimator`, :class:`Scene`, :class:`Output`.

A plugin class declares

* ``name``: kebab-case (``free-space``), unique within its kind;
* ``Config``: a nested :class:`PluginConfig` (pydantic, ``extra="forbid"``), every field with a
  description that states its unit and bounds;
* ``needs``: state fields it requires upstream (validated before the first frame);
* ``uses``: fields it reads when present, with the fallback documented in its docstring;
* ``provides``: fields it returns from :meth:`Estimator.process` / :meth:`Scene.process`, or that
  a sensor puts on its frames.

Lifecycle: ``__init__(config, context)`` → :meth:`open` → per frame ``read`` / ``process`` /
``emit`` → :meth:`finish` (normal end only) → :meth:`close` (always; idempotent).
"""

from __future__ import annotations

import logging
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

from pydantic import BaseModel, ConfigDict

from .state import Frame, State

__all__ = [
    "PluginConfig",
    "RunContext",
    "Plugin",
    "Sensor",
    "Estimator",
    "Scene",
    "Output",
    "SensorError",
    "PluginError",
    "KINDS",
]

_KEBAB = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")


class PluginConfig(BaseModel):
    """Base of every plugin's ``Config``: unknown keys are errors, values are validated on
    assignment too. Give every field ``Field(description=...)`` with its unit and bounds."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class SensorError(RuntimeError):
    """A sensor cannot deliver frames (no device, unplugged, unreadable file). Ends the run with
    a clear message and a non-zero exit; outputs are flushed."""


class PluginError(RuntimeError):
    """A plugin cannot work with what it was given (bad combination of config, missing input)."""


@dataclass
class RunContext:
    """What the core tells a plugin about the run it is part of.

    ``out_dir`` is the run's output folder (None when the run writes nothing); ``mode`` is
    ``offline`` or ``realtime``; ``report`` is this plugin's section of report.json: a plugin may
    put figures there (tracking losses, utterances, ...); ``profile`` is the resolved profile as a
    plain dict; ``feedback_delay`` is 1 when states are fed back to the sensor.
    """

    out_dir: Path | None = None
    mode: str = "offline"
    profile: dict[str, Any] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    log: logging.Logger = field(default_factory=lambda: logging.getLogger("navaid"))
    stop_event: threading.Event = field(default_factory=threading.Event)

    def path(self, name: str) -> Path | None:
        """A file in the run's output folder, or None when there is none."""
        return None if self.out_dir is None else self.out_dir / name


class Plugin:
    """Common base of the four plugin kinds. Subclass one of :class:`Sensor`,
    :class:`Estimator`, :class:`Scene` or :class:`Output`, never this class directly."""

    name: ClassVar[str] = ""
    kind: ClassVar[str] = ""
    Config: ClassVar[type[PluginConfig]] = PluginConfig
    needs: ClassVar[tuple[str, ...]] = ()
    uses: ClassVar[tuple[str, ...]] = ()
    provides: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: PluginConfig | None = None, context: RunContext | None = None):
        self.config = config if config is not None else self.Config()
        self.context = context if context is not None else RunContext()
        self._closed = False

    @property
    def log(self) -> logging.Logger:
        return self.context.log.getChild(self.name)

    def open(self) -> None:
        """Acquire resources (devices, files, threads). Called once before the first frame."""

    def finish(self) -> Mapping[str, Any] | None:
        """Called once after the last frame of a run that ended normally (not on a sensor error).

        Estimators may return ``{"poses": {frame_index: T_odom_camera}}`` to replace the per-frame
        poses written to trajectory.tum (e.g. after a final batch optimisation). Whatever else is
        returned is merged into this plugin's report section.
        """
        return None

    def close(self) -> None:
        """Release resources and flush. Safe to call more than once; subclasses implement
        :meth:`_close` instead."""
        if self._closed:
            return
        self._closed = True
        self._close()

    def _close(self) -> None:
        """Release resources; called at most once by :meth:`close`."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.name and not _KEBAB.match(cls.name):
            raise TypeError(f"plugin name {cls.name!r} of {cls.__qualname__} is not kebab-case")


class Sensor(Plugin):
    """Produces frames. ``provides`` lists the frame fields it fills (``color``, ``depth``, ...).

    ``live`` is True for devices (they pace themselves); False for files, which the realtime
    scheduler paces by their timestamps.
    """

    kind: ClassVar[str] = "sensor"
    live: ClassVar[bool] = False

    def read(self) -> Frame | None:
        """The next frame, or None at the end of the stream. Raise :class:`SensorError` when the
        device or file fails; the run then ends cleanly with a non-zero exit."""
        raise NotImplementedError

    def expected_frames(self) -> int | None:
        """How many frames a recording holds (for the progress bar), None when unknown/live."""
        return None

    def feedback(self, state: State) -> None:
        """Receives the previous frame's completed state when the sensor declares ``uses``
        (closed-loop simulation: the walker follows ``guidance``). Default: ignored."""

    def stats(self) -> Mapping[str, Any]:
        """Counters for report.json (e.g. ``{"corrupt_frames": 2}``)."""
        return {}


class Estimator(Plugin):
    """Estimates motion (``pose``, ``pose_information``, ``tracking``)."""

    kind: ClassVar[str] = "estimator"

    def process(self, state: State) -> Mapping[str, Any] | None:
        """Return the provided fields for this frame (a subset of ``provides``)."""
        raise NotImplementedError


class Scene(Plugin):
    """Interprets the scene (floor, free space, objects, guidance)."""

    kind: ClassVar[str] = "scene"

    def process(self, state: State) -> Mapping[str, Any] | None:
        """Return the provided fields for this frame (a subset of ``provides``)."""
        raise NotImplementedError


class Output(Plugin):
    """Turns states into something for the user or the researcher (phosphenes, speech, the
    cane's tip, files). In realtime mode each output runs on its own thread and sees the latest
    state (older ones are dropped and counted). ``provides`` of an output names fields it reports
    back (``cane``) into later states."""

    kind: ClassVar[str] = "output"

    def emit(self, state: State) -> Mapping[str, Any] | None:
        """Present one state. May return fields listed in ``provides`` (e.g. ``cane``), which the
        core puts on the next processed state."""
        raise NotImplementedError


KINDS: dict[str, type[Plugin]] = {
    "sensor": Sensor,
    "estimator": Estimator,
    "scene": Scene,
    "output": Output,
}

