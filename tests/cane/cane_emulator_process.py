"""The real ``navaid cane-emulator`` process on a real pty, for the cane and speech tests."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from pathlib import Path

NAVAID = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "navaid"


class EmulatorProcess:
    """``navaid cane-emulator ARGS`` as a subprocess: ``port`` from its first line, ``statuses``
    the parsed STATUS lines so far, :meth:`stop` → the final JSON line."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen(
            [str(NAVAID), "cane-emulator", "--duration", "120", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        first = self.proc.stdout.readline()
        if not first.startswith("PORT /dev/"):
            self.proc.kill()
            raise RuntimeError(f"emulator did not print its port: {first!r} {self.proc.stderr.read()}")
        self.port = first.split()[1]
        self.statuses: list[dict] = []
        self.final: dict | None = None
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if line.startswith("STATUS "):
                self.statuses.append(json.loads(line[len("STATUS ") :]))
            elif line.strip():
                self.final = json.loads(line)

    def wait_for(self, predicate, timeout: float = 10.0, past: bool = False) -> dict:
        """The first STATUS from now on (with ``past``: since the start) satisfying
        ``predicate``; fails after ``timeout`` s."""
        seen = 0 if past else len(self.statuses)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for status in self.statuses[seen:]:
                if predicate(status):
                    return status
            time.sleep(0.05)
        raise AssertionError(f"no emulator STATUS matched within {timeout} s; last: {self.statuses[-1:]}")

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=10)
        self._reader.join(timeout=5)
        assert self.final is not None, "the emulator printed no final JSON line"
        return self.final
