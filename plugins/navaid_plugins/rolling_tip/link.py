"""The serial link to the cane's microcontroller (pyserial): framing, a reader thread, counters.

:class:`CaneLink` opens the port, sends :class:`~.protocol.Message` objects with sequence
numbers, and runs a reader thread that decodes incoming bytes and hands each valid message to
``on_message(message, t)`` (``t`` = ``time.perf_counter()`` at reception). Frames with a bad CRC,
an unknown type or a wrong payload size are counted and dropped. A serial error (port closed,
device gone) ends the reader and calls ``on_error(link, exc)`` once.

Writes go straight to the port's (non-blocking) file descriptor with ``select``: pyserial's own
``write`` with a ``write_timeout`` raises a spurious "Write timeout" when the writing thread is
descheduled for longer than the timeout even though every byte was written (it checks the clock
after the write), which on a loaded machine made healthy links look dead. Here a write times out
only when bytes stay unsent for ``write_timeout``.
"""

from __future__ import annotations

import os
import select
import threading
import time
from typing import Callable

import serial

from .protocol import MalformedMessage, Message, SequenceCounter, StreamDecoder, encode, parse_message

__all__ = ["CaneLink", "LinkError"]


class LinkError(RuntimeError):
    """The serial link failed (open, read or write)."""


class CaneLink:
    """One open serial connection. ``read_timeout`` bounds how long the reader blocks (s);
    ``write_timeout`` how long a write may block before it counts as a fault (s)."""

    def __init__(
        self,
        port: str,
        baudrate: int,
        read_timeout: float,
        write_timeout: float,
        on_message: Callable[[Message, float], None],
        on_error: Callable[["CaneLink", BaseException], None],
    ):
        self.port = port
        self.write_timeout = write_timeout
        self.on_message = on_message
        self.on_error = on_error
        self.decoder = StreamDecoder()
        self.rx_seq = SequenceCounter()
        self.tx_seq = SequenceCounter()
        self.malformed_messages = 0
        self.frames_sent = 0
        self._write_lock = threading.Lock()
        self._closing = threading.Event()
        try:
            self.serial = serial.Serial(port, baudrate=baudrate, timeout=read_timeout)
            self.serial.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open {port}: {exc}") from exc
        self._reader = threading.Thread(target=self._read_loop, name=f"rolling-tip-reader {port}", daemon=True)
        self._reader.start()

    @property
    def alive(self) -> bool:
        return self._reader.is_alive() and not self._closing.is_set()

    def counters(self) -> dict[str, int]:
        return {
            "frames_received": self.decoder.frames - self.malformed_messages,
            "crc_errors": self.decoder.crc_errors,
            "malformed": self.decoder.malformed + self.malformed_messages,
            "frames_lost": self.rx_seq.lost,
            "frames_sent": self.frames_sent,
            "discarded_bytes": self.decoder.discarded_bytes,
        }

    def send(self, messages: list[Message] | tuple[Message, ...]) -> None:
        """Write the messages as one burst; :class:`LinkError` on failure."""
        if not messages:
            return
        with self._write_lock:
            self._write_all(b"".join(encode(m, self.tx_seq.take()) for m in messages))
            self.frames_sent += len(messages)

    def _write_all(self, data: bytes) -> None:
        try:
            fd = self.serial.fileno()
        except (serial.SerialException, ValueError) as exc:
            raise LinkError(f"write to {self.port} failed: {exc}") from exc
        pending = memoryview(data)
        deadline: float | None = None
        while pending:
            try:
                pending = pending[os.write(fd, pending) :]
            except BlockingIOError:
                pass
            except OSError as exc:
                raise LinkError(f"write to {self.port} failed: {exc}") from exc
            if pending:
                now = time.perf_counter()
                deadline = deadline if deadline is not None else now + self.write_timeout
                if now >= deadline:
                    raise LinkError(f"write to {self.port} timed out: {len(pending)} bytes unsent for {self.write_timeout:g} s")
                select.select([], [fd], [], deadline - now)

    def _read_loop(self) -> None:
        ser = self.serial
        try:
            while not self._closing.is_set():
                data = ser.read(max(1, ser.in_waiting))
                if not data:
                    continue
                t = time.perf_counter()
                for frame in self.decoder.feed(data):
                    try:
                        message = parse_message(frame)
                    except MalformedMessage:
                        self.malformed_messages += 1
                        continue
                    self.rx_seq.received(frame.seq)
                    self.on_message(message, t)
        except (serial.SerialException, OSError, TypeError) as exc:
            # pyserial raises TypeError from read() when the port is closed under it
            if not self._closing.is_set():
                self.on_error(self, exc)
        except Exception as exc:  # noqa: BLE001 - a failing handler must end in passive, not silence
            self.on_error(self, exc)

    def close(self) -> None:
        self._closing.set()
        try:
            self.serial.cancel_read()
            self.serial.close()
        except (serial.SerialException, OSError):
            pass
        if self._reader is not threading.current_thread():
            self._reader.join(timeout=1.0)
