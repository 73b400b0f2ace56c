"""espeak-ng through its command-line program: speak to the audio device or write a WAV file.

The text goes on stdin (``--stdin``) so that no phrase can be mistaken for an option; without
``-w`` espeak-ng plays through its own audio back-end (pcaudiolib: ALSA/PulseAudio). Voice:
``-v LANGUAGE[+VARIANT]`` (e.g. ``en-gb``, ``en+f3``), ``-s`` rate (words per minute), ``-p``
pitch (0–99), ``-a`` amplitude (0–200).
"""

from __future__ import annotations

import shutil
import subprocess
import wave
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Espeak", "SynthesisError", "check_result", "wav_duration"]


class SynthesisError(RuntimeError):
    """espeak-ng is missing or failed."""


@dataclass(frozen=True)
class Espeak:
    executable: str
    language: str
    voice: str | None
    rate_wpm: int
    pitch: int
    amplitude: int

    def resolve(self) -> str:
        path = shutil.which(self.executable)
        if path is None:
            raise SynthesisError(f"espeak-ng not found ({self.executable!r}); install the Debian package espeak-ng")
        return path

    def command(self, wav: Path | None) -> list[str]:
        voice = f"{self.language}+{self.voice}" if self.voice else self.language
        cmd = [self.resolve(), "-v", voice, "-s", str(self.rate_wpm), "-p", str(self.pitch), "-a", str(self.amplitude)]
        if wav is not None:
            cmd += ["-w", str(wav)]
        return [*cmd, "--stdin"]

    def start(self, text: str, wav: Path | None) -> subprocess.Popen:
        """Start synthesising ``text`` (to ``wav``, or played on the audio device)."""
        proc = subprocess.Popen(self.command(wav), stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            proc.stdin.write(text.encode("utf-8") + b"\n")
            proc.stdin.close()
        except BrokenPipeError as exc:
            proc.kill()
            raise SynthesisError(f"espeak-ng exited at once: {exc}") from exc
        return proc


def check_result(proc: subprocess.Popen) -> None:
    """Raise :class:`SynthesisError` when a finished espeak-ng failed. espeak-ng exits 0 even
    when it cannot open the audio device; it then prints a line starting with ``error:``."""
    stderr = proc.stderr.read().decode("utf-8", "replace") if proc.stderr else ""
    errors = [line for line in stderr.splitlines() if line.lower().startswith("error")]
    if proc.returncode != 0 or errors:
        detail = errors[-1] if errors else stderr.strip()[-300:]
        raise SynthesisError(f"espeak-ng failed (exit {proc.returncode}): {detail}")


def wav_duration(path: Path) -> float:
    """Length of a WAV file (s)."""
    with wave.open(str(path), "rb") as w:
        return w.getnframes() / float(w.getframerate())
