"""What the speech output says: spoken phrases for obstacles, objects, guidance and the cane's
mode, composed from the state only when something changed.

Phrases (English; espeak-ng's ``language`` only changes the pronunciation):

* obstacles — ``"obstacle ahead, one metre, left"``: the nearest obstacle within
  ``obstacle_range_m``; side from the bearing (±15° straight ahead, beyond ±60° "on the left");
* objects — ``"stairway ahead, three metres"``: the nearest of each class within
  ``object_range_m`` (ground, wall and foot are not announced; parallelepiped is said "box");
* guidance — its ``instruction`` when it changes; ``"you have arrived"`` on arrival;
* cane — ``"cane active"``, ``"cane passive"``, ``"cane passive, no guidance"``,
  ``"cane fault, white cane mode"`` when the mode changes.

Distances are rounded to half metres up to 2 m and to whole metres beyond, and said in words.
Priorities: SAFETY (an obstacle or a stairway within ``safety_distance_m``, a cane fault) >
NAVIGATION (guidance, cane mode, stairways/doorways/hallways, farther obstacles) > INFO (other
objects). A key (``obstacle``, ``object:stairway``, ``guidance``, ``cane``) is announced again
when its phrase changes; obstacles and objects at most every ``key_interval_s`` unless their
priority rises.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import IntEnum
from itertools import count

from navaid import State

__all__ = ["Priority", "Message", "MessageComposer", "distance_words", "side_phrase", "place_phrase"]

_WORDS = (
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen "
    "fifteen sixteen seventeen eighteen nineteen twenty"
).split()
_SILENT_LABELS = {"ground", "wall", "foot"}
_SPOKEN_LABEL = {"parallelepiped": "box"}
_NAVIGATION_LABELS = {"stairway", "doorway", "hallway"}
_FAULT_REASONS = {"link-fault", "exception", "firmware-fault", "steep", "shutdown"}
_ids = count(1)


class Priority(IntEnum):
    INFO = 0
    NAVIGATION = 1
    SAFETY = 2


@dataclass
class Message:
    """One phrase to say. ``t_state``: host time (``time.perf_counter()``, s) at which the core
    received the frame of the state it comes from; ``t_queued`` when it was composed and queued
    (the state change reaching the speech output); ``wall_time`` Unix time when queued."""

    text: str
    priority: Priority
    key: str
    t_state: float
    t_queued: float = field(default_factory=time.perf_counter)
    wall_time: float = field(default_factory=time.time)
    id: int = field(default_factory=lambda: next(_ids))


def distance_words(metres: float) -> str:
    """``0.4`` → "half a metre", ``1.0`` → "one metre", ``1.5`` → "one and a half metres",
    ``3.2`` → "three metres", ``27`` → "27 metres"."""
    if metres < 0.75:
        return "half a metre"
    if metres <= 2.25:
        halves = round(metres * 2)
        whole, half = divmod(halves, 2)
        if whole == 1 and not half:
            return "one metre"
        return f"{_WORDS[whole]} and a half metres" if half else f"{_WORDS[whole]} metres"
    n = round(metres)
    return f"{_WORDS[n]} metres" if n < len(_WORDS) else f"{n} metres"


def side_phrase(bearing: float) -> tuple[str, str]:
    """(where, side) for a bearing (rad, positive left): ("ahead", "") within ±15°,
    ("ahead", "left"/"right") within ±60°, else ("on the left"/"on the right", "")."""
    deg = math.degrees(bearing)
    side = "left" if deg > 0 else "right"
    if abs(deg) <= 15.0:
        return "ahead", ""
    if abs(deg) <= 60.0:
        return "ahead", side
    return f"on the {side}", ""


def place_phrase(name: str, distance: float, bearing: float) -> str:
    """``"obstacle ahead, one metre, left"`` / ``"chair on the right, two metres"``."""
    where, side = side_phrase(bearing)
    text = f"{name} {where}, {distance_words(distance)}"
    return f"{text}, {side}" if side else text


@dataclass
class _Announced:
    text: str
    priority: Priority
    t: float


class MessageComposer:
    """Turns successive states into messages, one per changed key (see the module docstring).
    Distances in metres, times in seconds."""

    def __init__(self, safety_distance: float, obstacle_range: float, object_range: float, key_interval: float):
        self.safety_distance = safety_distance
        self.obstacle_range = obstacle_range
        self.object_range = object_range
        self.key_interval = key_interval
        self._announced: dict[str, _Announced] = {}
        self._cane_mode: str | None = None
        self._arrived = False

    def _candidates(self, state: State) -> dict[str, tuple[str, Priority]]:
        out: dict[str, tuple[str, Priority]] = {}
        near = [o for o in state.obstacles or () if 0 <= o.distance <= self.obstacle_range]
        if near:
            o = min(near, key=lambda o: o.distance)
            prio = Priority.SAFETY if o.distance <= self.safety_distance else Priority.NAVIGATION
            out["obstacle"] = (place_phrase("obstacle", o.distance, o.bearing), prio)
        nearest: dict[str, object] = {}
        for obj in state.objects or ():
            if obj.label in _SILENT_LABELS or not 0 <= obj.distance <= self.object_range:
                continue
            if obj.label not in nearest or obj.distance < nearest[obj.label].distance:
                nearest[obj.label] = obj
        for label, obj in nearest.items():
            if label == "stairway" and obj.distance <= self.safety_distance:
                prio = Priority.SAFETY
            else:
                prio = Priority.NAVIGATION if label in _NAVIGATION_LABELS else Priority.INFO
            out[f"object:{label}"] = (place_phrase(_SPOKEN_LABEL.get(label, label), obj.distance, obj.bearing), prio)
        guidance = state.guidance
        if guidance is not None:
            if guidance.arrived and not self._arrived:
                out["guidance"] = ("you have arrived", Priority.NAVIGATION)
            elif guidance.instruction:
                out["guidance"] = (guidance.instruction.strip(), Priority.NAVIGATION)
            self._arrived = bool(guidance.arrived)
        return out

    def _cane_message(self, state: State) -> tuple[str, Priority] | None:
        cane = state.cane
        if cane is None:
            return None
        previous, self._cane_mode = self._cane_mode, cane.mode
        if previous == cane.mode or (previous is None and cane.mode == "passive"):
            return None  # the cane starts as a white cane: only leaving that is news
        if cane.mode == "active":
            return "cane active", Priority.NAVIGATION
        if cane.reason in _FAULT_REASONS:
            return "cane fault, white cane mode", Priority.SAFETY
        if cane.reason in ("no-guidance", "stale-guidance"):
            return "cane passive, no guidance", Priority.NAVIGATION
        return "cane passive", Priority.NAVIGATION

    def compose(self, state: State, now: float | None = None) -> list[Message]:
        """The messages this state calls for (possibly none)."""
        now = time.perf_counter() if now is None else now
        t_state = state.t_received or now
        candidates = self._candidates(state)
        for key in [k for k in self._announced if k.startswith(("obstacle", "object:")) and k not in candidates]:
            del self._announced[key]  # gone: announce again when it comes back
        messages = []
        for key, (text, prio) in candidates.items():
            last = self._announced.get(key)
            throttled = key != "guidance" and last is not None and now - last.t < self.key_interval and prio <= last.priority
            if last is not None and (last.text == text or throttled):
                continue
            self._announced[key] = _Announced(text, prio, now)
            messages.append(Message(text=text, priority=prio, key=key, t_state=t_state, t_queued=now))
        cane = self._cane_message(state)
        if cane is not None:
            messages.append(Message(text=cane[0], priority=cane[1], key="cane", t_state=t_state, t_queued=now))
        return messages
