"""Output plugin ``speech``: espeak-ng messages about obstacles, objects, guidance and the cane.

:meth:`SpeechOutput.emit` composes messages from the state (:mod:`.messages`) and queues them
(:mod:`.policy`); a worker thread synthesises them one utterance at a time with espeak-ng
(:mod:`.synth`), to the audio device or, with ``wav_dir``, to numbered WAV files. With
``wav_realtime`` (default) the worker stays busy for each WAV's duration, as if it were played,
so the queue behaves as it would with a loudspeaker. Every message is logged to ``speech.jsonl``
in the run's folder with its time, text, priority, key, and whether it was spoken (with the
utterance number, ``latency_ms`` from the state reaching this output to the start of synthesis,
``end_to_end_ms`` from the core receiving that state's frame, the WAV and whether it was
interrupted) or dropped (duplicate, superseded, stale, shutdown, error).
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from pydantic import Field

from navaid import Output, PluginConfig, PluginError, State

from .messages import Message, MessageComposer, Priority
from .policy import Dropped, SpeechQueue
from .synth import Espeak, SynthesisError, check_result, wav_duration

__all__ = ["SpeechOutput", "SpeechConfig"]


class SpeechConfig(PluginConfig):
    wav_dir: str | None = Field(None, description="write each utterance as a WAV file into this folder instead of playing it (a relative path is inside the run's output folder, or the working directory when the run writes nothing); None = audio device")
    wav_realtime: bool = Field(True, description="with wav_dir, hold the speaker busy for each WAV's duration as if it were played")
    executable: str = Field("espeak-ng", description="the espeak-ng program (name on PATH or path)")
    language: str = Field("en", description="espeak-ng voice/language, e.g. en, en-gb, en-us")
    voice: str | None = Field(None, description="espeak-ng voice variant, e.g. f3, m2; None = the language's default")
    rate_wpm: int = Field(175, ge=80, le=450, description="speaking rate (words per minute), [80, 450]")
    pitch: int = Field(50, ge=0, le=99, description="pitch (espeak-ng units), [0, 99]")
    amplitude: int = Field(100, ge=0, le=200, description="loudness (espeak-ng units), [0, 200]")
    safety_distance_m: float = Field(1.5, gt=0, le=10, description="obstacles/stairways nearer than this are safety messages (m), (0, 10]")
    obstacle_range_m: float = Field(3.0, gt=0, le=20, description="announce the nearest obstacle within this distance (m), (0, 20]")
    object_range_m: float = Field(6.0, gt=0, le=30, description="announce recognised objects within this distance (m), (0, 30]")
    key_interval_s: float = Field(2.0, ge=0, le=60, description="re-announce a changed obstacle/object at most this often unless it got more urgent (s), [0, 60]")
    repeat_s: float = Field(5.0, ge=0, le=120, description="the same text is not repeated within this time (s), [0, 120]")
    min_interval_s: float = Field(1.0, ge=0, le=10, description="least time between the starts of two utterances, and the least a safety utterance plays before newer news of the same key interrupts it; a safety message during or after a less important utterance ignores it (s), [0, 10]")
    max_age_safety_s: float = Field(3.0, gt=0, le=30, description="a safety message not started within this time is dropped as stale (s), (0, 30]")
    max_age_s: float = Field(2.0, gt=0, le=30, description="another message not started within this time is dropped as stale (s), (0, 30]")
    phrases_per_utterance: int = Field(2, ge=1, le=5, description="messages of different keys joined into one utterance (count), [1, 5]")
    drain_timeout_s: float = Field(10.0, ge=0, le=60, description="at the end of a run, keep speaking fresh messages for at most this long (s), [0, 60]")


class SpeechOutput(Output):
    """Speech feedback with espeak-ng: safety first, de-duplicated, never behind."""

    name = "speech"
    Config = SpeechConfig
    uses = ("obstacles", "objects", "guidance", "cane")

    def open(self) -> None:
        c = self.config
        self.synth = Espeak(c.executable, c.language, c.voice, c.rate_wpm, c.pitch, c.amplitude)
        try:
            self.synth.resolve()
        except SynthesisError as exc:
            raise PluginError(str(exc)) from exc
        self.composer = MessageComposer(c.safety_distance_m, c.obstacle_range_m, c.object_range_m, c.key_interval_s)
        self.queue = SpeechQueue(c.repeat_s, c.max_age_safety_s, c.max_age_s, c.phrases_per_utterance)
        self.wav_dir: Path | None = None
        if c.wav_dir is not None:
            wav_dir = Path(c.wav_dir)
            if not wav_dir.is_absolute() and self.context.out_dir is not None:
                wav_dir = self.context.out_dir / wav_dir
            wav_dir.mkdir(parents=True, exist_ok=True)
            self.wav_dir = wav_dir
        log_path = self.context.path("speech.jsonl")
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log_file = open(log_path, "w", encoding="utf-8") if log_path is not None else None
        self._cond = threading.Condition()
        self._stop = False
        self._draining = False
        self._busy = False
        self._current: list[Message] | None = None
        self._current_start = 0.0
        self._last_priority = Priority.INFO
        self._next_start = 0.0
        self.utterances: list[dict[str, Any]] = []
        self.dropped: dict[str, int] = {}
        self.latencies_ms: list[float] = []
        self.end_to_end_ms: list[float] = []
        self.errors = 0
        self._worker = threading.Thread(target=self._work, name="speech-worker", daemon=True)
        self._worker.start()

    @property
    def speaking(self) -> bool:
        """An utterance is being synthesised or played."""
        return self._busy

    # -- queueing --------------------------------------------------------------------------
    def submit(self, message: Message) -> None:
        """Queue one message (thread-safe); a safety message may interrupt the current utterance."""
        with self._cond:
            self._log_dropped(self.queue.offer(message, time.perf_counter()))
            self._cond.notify_all()

    def emit(self, state: State) -> Mapping[str, Any] | None:
        for message in self.composer.compose(state):
            self.submit(message)
        return None

    # -- the log ---------------------------------------------------------------------------
    def _write(self, record: dict[str, Any]) -> None:
        if self._log_file is not None:
            self._log_file.write(json.dumps(record) + "\n")
            self._log_file.flush()

    def _record(self, message: Message, spoken: bool, reason: str = "", **extra: Any) -> None:
        self._write(
            {
                "time": round(message.wall_time, 4),
                "text": message.text,
                "priority": message.priority.name.lower(),
                "key": message.key,
                "spoken": spoken,
                "reason": reason,
                **extra,
            }
        )

    def _log_dropped(self, dropped: list[Dropped]) -> None:
        for d in dropped:
            self.dropped[d.reason] = self.dropped.get(d.reason, 0) + 1
            self._record(d.message, spoken=False, reason=d.reason)

    # -- the worker ------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._stop:
                    now = time.perf_counter()
                    if len(self.queue) and (now >= self._next_start or self._safety_may_skip_the_gap()):
                        break
                    if self._draining and not len(self.queue):
                        break
                    wait = self._next_start - now if len(self.queue) else 0.5
                    self._cond.wait(max(0.001, min(wait, 0.5)))
                if self._stop or (self._draining and not len(self.queue)):
                    self._busy = False
                    self._cond.notify_all()
                    return
                now = time.perf_counter()
                chosen, dropped = self.queue.take(now)
                self._log_dropped(dropped)
                if not chosen:
                    continue
                self._busy = True
                self._current, self._current_start = chosen, now
                self._last_priority = max(m.priority for m in chosen)
            interrupted = self._utter(chosen)
            with self._cond:
                self._busy = False
                self._current = None
                if interrupted:
                    self._next_start = time.perf_counter()
                self._cond.notify_all()

    def _safety_may_skip_the_gap(self) -> bool:
        """A pending safety message need not wait ``min_interval_s`` after a less important
        utterance (caller holds the lock)."""
        return self._last_priority < Priority.SAFETY and self.queue.has_safety()

    def _interrupt_requested(self) -> bool:
        with self._cond:
            if self._stop:
                return True
            if self._current is None:
                return False
            played = time.perf_counter() - self._current_start
            return self.queue.interrupts(self._current, played, self.config.min_interval_s)

    def _wait_interruptibly(self, until: float, proc: subprocess.Popen | None = None) -> bool:
        """Wait until ``until`` (perf_counter s) or the process ends; True if interrupted."""
        while True:
            if self._interrupt_requested():
                return True
            if proc is not None and proc.poll() is not None:
                return False
            if proc is None and time.perf_counter() >= until:
                return False
            with self._cond:
                self._cond.wait(0.005)

    def _utter(self, messages: list[Message]) -> bool:
        """Say one utterance; True when it was interrupted."""
        number = len(self.utterances) + 1
        text = ". ".join(m.text for m in messages)
        wav = None if self.wav_dir is None else self.wav_dir / f"utterance-{number:04d}.wav"
        t_start = time.perf_counter()
        with self._cond:
            self._next_start = t_start + self.config.min_interval_s
        latencies = [(t_start - m.t_queued) * 1e3 for m in messages]
        end_to_end = [(t_start - m.t_state) * 1e3 for m in messages]
        interrupted = False
        duration = None
        error = ""
        try:
            proc = self.synth.start(text, wav)
            if wav is None:
                interrupted = self._wait_interruptibly(float("inf"), proc)
                if interrupted:
                    proc.terminate()
                proc.wait(timeout=5)
            else:
                proc.wait(timeout=30)
            if not interrupted:
                check_result(proc)
            if wav is not None:
                duration = wav_duration(wav)
                if self.config.wav_realtime:
                    interrupted = self._wait_interruptibly(t_start + duration)
        except (SynthesisError, OSError, subprocess.TimeoutExpired) as exc:
            self.errors += 1
            error = f"{type(exc).__name__}: {exc}"
            if self.errors <= 3:
                self.log.error("speech synthesis failed: %s", error)
        played = time.perf_counter() - t_start
        self.latencies_ms += latencies
        self.end_to_end_ms += end_to_end
        self.utterances.append(
            {"n": number, "text": text, "priority": messages[0].priority.name.lower(), "t_start": t_start, "interrupted": interrupted, "duration_s": duration}
        )
        with self._cond:
            for m, latency, e2e in zip(messages, latencies, end_to_end):
                self._record(
                    m,
                    spoken=not error,
                    reason="error" if error else "",
                    utterance=number,
                    latency_ms=round(latency, 2),
                    end_to_end_ms=round(e2e, 2),
                    interrupted=interrupted,
                    wav=None if wav is None else str(wav),
                    duration_s=None if duration is None else round(duration, 3),
                    played_s=round(played, 3),
                    **({"error": error} if error else {}),
                )
        return interrupted

    # -- lifecycle -------------------------------------------------------------------------
    def finish(self) -> Mapping[str, Any] | None:
        """Let the worker say what is still fresh (up to ``drain_timeout_s``), then report."""
        deadline = time.perf_counter() + self.config.drain_timeout_s
        with self._cond:
            self._draining = True
            self._cond.notify_all()
            while (len(self.queue) or self._busy) and time.perf_counter() < deadline:
                self._cond.wait(0.05)
        lat = sorted(self.latencies_ms)
        e2e = sorted(self.end_to_end_ms)
        return {
            "utterances": len(self.utterances),
            "interrupted": sum(u["interrupted"] for u in self.utterances),
            "dropped": dict(self.dropped),
            "errors": self.errors,
            "latency_ms_p50": lat[len(lat) // 2] if lat else None,
            "latency_ms_max": lat[-1] if lat else None,
            "end_to_end_ms_p50": e2e[len(e2e) // 2] if e2e else None,
            "end_to_end_ms_max": e2e[-1] if e2e else None,
        }

    def _close(self) -> None:
        if not hasattr(self, "_worker"):
            return
        with self._cond:
            self._stop = True
            self._log_dropped(self.queue.drain())
            self._cond.notify_all()
        self._worker.join(timeout=10)
        if self._log_file is not None:
            self._log_file.close()
