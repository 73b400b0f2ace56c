"""``navaid cane-emulator``: the reference firmware on a pseudo-terminal.

Creates a pty, prints ``PORT /dev/pts/N`` as the first line of stdout, then runs the
:class:`~.firmware.Firmware` over a :class:`~.cane_model.CaneModel` at 1 kHz: host bytes are
acted on as soon as they arrive (``select``), telemetry goes out every 10 ms. Every second it
prints ``STATUS {json}``; on SIGTERM/SIGINT (or after ``--duration``) it prints one last plain
JSON line with the same fields and exits 0.

The emulator keeps its own handle on the pty's slave side (in raw mode) so that the pty survives a
host that dies or reconnects; telemetry written while no host reads is dropped when the pty's
buffer is full (counted in ``tx_dropped_bytes``).
"""

from __future__ import annotations

import errno
import json
import math
import os
import select
import signal
import sys
import time
import tty
from typing import TextIO

import click

from .cane_model import CaneModel, UserModel
from .firmware import FaultWindow, Firmware, KeyPress
from .kinematics import TipGeometry
from .protocol import Fault, Key

__all__ = ["Emulator", "cane_emulator_command", "DEFAULT_GEOMETRY"]

#: the simulated cane's geometry; the rolling-tip output's defaults match it.
DEFAULT_GEOMETRY = TipGeometry(tip_radius=0.025, gear_ratio=19.0, cane_length=1.2, counts_per_rev=2048)

TICK_S = 0.001
MAX_TX_BACKLOG = 4096


class Emulator:
    """The firmware on a pty. :meth:`run` blocks until :meth:`stop` (signal) or ``duration``."""

    def __init__(self, firmware: Firmware, out: TextIO = sys.stdout, status_period_s: float = 1.0):
        self.firmware = firmware
        self.out = out
        self.status_period_s = status_period_s
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self.slave)
        self._stop = False
        self._tx = bytearray()
        self.tx_dropped_bytes = 0

    def stop(self, *_args) -> None:
        self._stop = True

    def status(self) -> dict:
        return {**self.firmware.status(), "port": self.port, "tx_dropped_bytes": self.tx_dropped_bytes}

    def _print(self, line: str) -> None:
        self.out.write(line + "\n")
        self.out.flush()

    def _write(self, data: bytes) -> None:
        self._tx += data
        if not self._tx:
            return
        try:
            n = os.write(self.master, self._tx)
            del self._tx[:n]
        except BlockingIOError:
            pass
        except OSError as exc:
            if exc.errno not in (errno.EIO, errno.EAGAIN):
                raise
        if len(self._tx) > MAX_TX_BACKLOG:
            self.tx_dropped_bytes += len(self._tx)
            self._tx.clear()

    def run(self, duration: float | None = None) -> dict:
        self._print(f"PORT {self.port}")
        t0 = time.monotonic()
        next_tick = next_status = 0.0
        try:
            while not self._stop:
                now = time.monotonic() - t0
                if duration is not None and now >= duration:
                    break
                ready, _, _ = select.select([self.master], [], [], max(0.0, next_tick - now))
                now = time.monotonic() - t0
                if ready:
                    try:
                        data = os.read(self.master, 4096)
                    except (BlockingIOError, InterruptedError):
                        data = b""
                    except OSError as exc:  # EIO: no slave open (cannot happen while we hold one)
                        if exc.errno != errno.EIO:
                            raise
                        data = b""
                    if data:
                        self.firmware.receive(data, now)
                if now >= next_tick:
                    next_tick = now + TICK_S
                    self._write(self.firmware.step(now))
                if now >= next_status:
                    next_status += self.status_period_s
                    self._print("STATUS " + json.dumps(self.status()))
        finally:
            final = self.status()
            self._print(json.dumps(final))
            os.close(self.master)
            os.close(self.slave)
        return final


def _parse_press(text: str) -> KeyPress:
    """``T:KEY`` or ``T:KEY:corrupt`` (T in s; KEY active, passive or auto)."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "corrupt"):
        raise click.BadParameter(f"{text!r}: expected T:KEY or T:KEY:corrupt")
    try:
        key = Key[parts[1].upper()]
    except KeyError:
        raise click.BadParameter(f"{text!r}: KEY must be one of {', '.join(k.name.lower() for k in Key)}") from None
    return KeyPress(t=float(parts[0]), key=int(key), corrupt=len(parts) == 3)


_HARDWARE_FAULTS = ("motor", "encoder", "imu", "power")


def _parse_fault(text: str) -> FaultWindow:
    """``T:NAME:DURATION`` (s; NAME motor, encoder, imu or power)."""
    parts = text.split(":")
    if len(parts) != 3 or parts[1] not in _HARDWARE_FAULTS:
        raise click.BadParameter(f"{text!r}: expected T:NAME:DURATION with NAME one of {', '.join(_HARDWARE_FAULTS)}")
    return FaultWindow(t=float(parts[0]), fault=Fault[parts[1].upper()], duration=float(parts[2]))


@click.command("cane-emulator")
@click.option("--user", type=click.Choice(["follow", "swing", "follow-then-swing"]), default="follow", show_default=True, help="What the simulated user does with the cane.")
@click.option("--follow-s", type=click.FloatRange(min=0), default=3.0, show_default=True, help="follow-then-swing: seconds of following before the swing.")
@click.option("--swing-s", type=click.FloatRange(min=0), default=math.inf, help="follow-then-swing: seconds of swinging before following again (default: until the end).")
@click.option("--swing-deg", type=click.FloatRange(min=0), default=20.0, show_default=True, help="Swing amplitude (degrees either side).")
@click.option("--swing-hz", type=click.FloatRange(min=0.01), default=1.0, show_default=True, help="Swing frequency (Hz).")
@click.option("--press", "presses", multiple=True, metavar="T:KEY[:corrupt]", help="Press a keypad key at T seconds (active, passive, auto); ':corrupt' sends it with a bad CRC. Repeatable.")
@click.option("--fault", "faults", multiple=True, metavar="T:NAME:DURATION", help="Raise a hardware fault flag (motor, encoder, imu, power) at T seconds for DURATION seconds. Repeatable.")
@click.option("--watchdog-ms", type=click.FloatRange(min=1), default=200.0, show_default=True, help="Clutch released when heartbeats stop for this long (ms).")
@click.option("--duration", type=click.FloatRange(min=0), help="Stop after this many seconds (default: until SIGTERM/SIGINT).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the IMU noise.")
def cane_emulator_command(user, follow_s, swing_s, swing_deg, swing_hz, presses, faults, watchdog_ms, duration, seed) -> None:
    """Reference cane firmware speaking the navaid cane protocol over a new pty.

    First stdout line: PORT /dev/pts/N. Then STATUS {json} every second and, on SIGTERM, a last
    JSON line (frames_received, crc_errors, heartbeats, watchdog_trips, watchdog_latency_ms,
    clutch_engaged, mode_switches, slip_to_passive_ms, ...).
    """
    model = CaneModel(
        geometry=DEFAULT_GEOMETRY,
        user=UserModel(
            behaviour=user,
            follow_s=follow_s,
            swing_s=swing_s,
            swing_amplitude=math.radians(swing_deg),
            swing_frequency=swing_hz,
        ),
        seed=seed,
    )
    firmware = Firmware(
        model=model,
        watchdog_s=watchdog_ms * 1e-3,
        presses=[_parse_press(p) for p in presses],
        fault_windows=[_parse_fault(f) for f in faults],
    )
    emulator = Emulator(firmware)
    signal.signal(signal.SIGTERM, emulator.stop)
    signal.signal(signal.SIGINT, emulator.stop)
    emulator.run(duration)
