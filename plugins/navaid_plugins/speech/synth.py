"""espeak-ng through its command-line program: speak to the audio device or write a WAV file.

The text goes on stdin (``--stdin``) so that no phrase can be mistaken for an option. Voice:
``-v LANGUAGE[+VARIANT]`` (e.g. ``en-gb``, ``en+f3``), ``-s`` rate (words per minute), ``-p``
pitch (0–99), ``-a`` amplitude (0–200).
"""

from __future__ import annotations

import shutil
import subprocess
import wave
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Espeak", "SynthesisError", "wav_duration"]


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


def wav_duration(path: Path) -> float:
    """Length of a WAV file (s)."""
    with wave.open(str(path), "rb") as w:
        return w.getnframes() / float(w.getframerate())
