"""The speech queue's policy: de-duplication, staleness, priorities and interruption, so that
speech never falls behind the world.

* :meth:`SpeechQueue.offer`: a message whose text was spoken less than ``repeat_s`` ago is
  dropped (``duplicate``); a pending message with the same key is replaced (``superseded``).
* :meth:`SpeechQueue.take`: pending messages older than their priority's maximum age are dropped
  (``stale``); the most important, newest message is said, joined with the next newest ones of
  the same priority (other keys, up to ``phrases_per_utterance`` phrases); everything else still
  pending is dropped (``superseded``): only what arrives while this utterance plays may be said
  next.
* :meth:`SpeechQueue.interrupts`: a SAFETY message interrupts an utterance of lower priority at
  once, and a safety utterance about the same key (newer news of the same obstacle) once that
  has played for ``min_play_s``.

Pure logic: times are ``time.perf_counter()`` seconds passed in by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

from .messages import Message, Priority

__all__ = ["SpeechQueue", "Dropped"]


@dataclass(frozen=True)
class Dropped:
    message: Message
    reason: str


class SpeechQueue:
    def __init__(self, repeat_s: float, max_age_safety_s: float, max_age_s: float, phrases_per_utterance: int):
        self.repeat_s = repeat_s
        self.max_age_safety_s = max_age_safety_s
        self.max_age_s = max_age_s
        self.phrases_per_utterance = phrases_per_utterance
        self.pending: dict[str, Message] = {}
        self._spoken_at: dict[str, float] = {}

    def __len__(self) -> int:
        return len(self.pending)

    def _recently_spoken(self, text: str, now: float) -> bool:
        t = self._spoken_at.get(text)
        return t is not None and now - t < self.repeat_s

    def offer(self, message: Message, now: float) -> list[Dropped]:
        """Queue ``message``; what this dropped."""
        if self._recently_spoken(message.text, now):
            return [Dropped(message, "duplicate")]
        dropped = []
        previous = self.pending.get(message.key)
        if previous is not None:
            dropped.append(Dropped(previous, "superseded"))
        self.pending[message.key] = message
        return dropped

    def max_age(self, priority: Priority) -> float:
        return self.max_age_safety_s if priority == Priority.SAFETY else self.max_age_s

    def take(self, now: float) -> tuple[list[Message], list[Dropped]]:
        """(messages to say now as one utterance, messages dropped)."""
        dropped = []
        for key, message in list(self.pending.items()):
            if now - message.t_queued > self.max_age(message.priority):
                dropped.append(Dropped(self.pending.pop(key), "stale"))
            elif self._recently_spoken(message.text, now):
                dropped.append(Dropped(self.pending.pop(key), "duplicate"))
        ranked = sorted(self.pending.values(), key=lambda m: (m.priority, m.t_queued), reverse=True)
        chosen = [m for m in ranked if m.priority == ranked[0].priority][: self.phrases_per_utterance] if ranked else []
        dropped += [Dropped(m, "superseded") for m in ranked if m not in chosen]
        self.pending.clear()
        for message in chosen:
            self._spoken_at[message.text] = now
        return chosen, dropped

    def has_safety(self) -> bool:
        return any(m.priority == Priority.SAFETY for m in self.pending.values())

    def interrupts(self, current: list[Message], played_s: float, min_play_s: float) -> bool:
        """Whether a pending message should cut the utterance of ``current`` messages short after
        it has played for ``played_s``."""
        priority = max(m.priority for m in current)
        if priority < Priority.SAFETY:
            return self.has_safety()
        keys = {m.key for m in current}
        return played_s >= min_play_s and any(
            m.priority == Priority.SAFETY and m.key in keys for m in self.pending.values()
        )

    def drain(self) -> list[Dropped]:
        """Drop everything pending (``shutdown``)."""
        dropped = [Dropped(m, "shutdown") for m in self.pending.values()]
        self.pending.clear()
        return dropped
